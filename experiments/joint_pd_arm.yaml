# yaml-language-server: $schema=../schemas/experiment.schema.json
# Independent joint PD on the two-link arm, on computed_torque_arm.yaml's trajectory: the
# baseline computed torque is measured against. Not a new family: `state_feedback` with a
# diagonal gain K = [[Kp1, 0, Kd1, 0], [0, Kp2, 0, Kd2]] on the measured state (q1, q2,
# q1_dot, q2_dot), i.e. τ_i = u_eq,i − Kp_i·(q_i − q_eq,i) − Kd_i·q̇_i + N̄·(r − q_eq) with
# no velocity or acceleration feed-forward. tracking: nbar makes the LINEARISED loop's
# static gain identity at the pose q_eq = (0, 0): N̄ = Kp + ∂g/∂q(q_eq) (the gravity
# stiffness there), u_eq the gravity torque there. Gains: computed torque's Kp = 100 1/s²,
# Kd = 20 1/s times the arm's inertia at q = 0 (M11 = 2.667, M22 = 0.3333 kg·m²), so both
# loops have the same bandwidth about the starting pose. Without a model the joints lag the
# path and gravity and coupling away from q_eq show as errors of centiradians and more.
version: 1
name: joint-pd-arm
description: >-
  Independent joint PD (state feedback with a diagonal gain) on the two-link arm, tracking
  the quintic joint trajectories of computed-torque-arm: the baseline without a model.
plant: {kind: library, model: two_link_arm}
controller:
  kind: state_feedback
  K: [[266.7, 0, 53.33, 0], [0, 33.33, 0, 6.667]]
  tracking: nbar
  sample_time: 0.001
reference:
  - {kind: trajectory, channel: 1, waypoints: [[0.5, 0.0], [2.0, 1.2], [3.5, 0.3], [4.5, 0.3]]}
  - {kind: trajectory, channel: 2, waypoints: [[0.5, 0.0], [2.0, -1.0], [3.5, 0.8], [4.5, 0.8]]}
simulation: {duration: 5.0, dt: 0.001}
checks:
  - {metric: closed_loop_stable}
  - {metric: y1.tracking_error_max, max: 0.5}
  - {metric: y2.tracking_error_max, max: 0.5}
report: {figures: [response, error, control, states], formats: [png]}
