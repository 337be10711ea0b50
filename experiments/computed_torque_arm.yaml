# yaml-language-server: $schema=../schemas/experiment.schema.json
# Computed torque on the NONLINEAR two_link_arm library model (Spong et al. 2006, §7.4.1:
# two uniform 1 kg, 1 m links in a vertical plane, q1 from the horizontal, q2 relative to
# link 1), with an EXACT model: τ = M(q)·v + C(q, q̇)·q̇ + g(q),
# v = q̈_d + Kd·(q̇_d − q̇) + Kp·(q_d − q) every 1 ms. Kp = ω², Kd = 2ω with ω = 10 rad/s:
# the error obeys ë + 20·ė + 100·e = 0 (critically damped). Both joints follow quintic
# rest-to-rest segments through the waypoints; q̇_d and q̈_d are the quintics' own
# derivatives (feed-forward). Compare joint_pd_arm.yaml (same trajectory, no model) and
# computed_torque_arm_payload.yaml (the model misses a tip payload).
version: 1
name: computed-torque-arm
description: >-
  Computed torque with an exact model on the two-link arm tracking quintic joint
  trajectories; the tracking error stays below 1e-3 rad on both joints.
plant: {kind: library, model: two_link_arm}
controller: {kind: computed_torque, kp: [100, 100], kd: [20, 20], sample_time: 0.001}
reference:
  - {kind: trajectory, channel: 1, waypoints: [[0.5, 0.0], [2.0, 1.2], [3.5, 0.3], [4.5, 0.3]]}
  - {kind: trajectory, channel: 2, waypoints: [[0.5, 0.0], [2.0, -1.0], [3.5, 0.8], [4.5, 0.8]]}
simulation: {duration: 5.0, dt: 0.001}
checks:
  - {metric: closed_loop_stable}
  - {metric: y1.tracking_error_max, max: 0.001}
  - {metric: y2.tracking_error_max, max: 0.001}
report: {figures: [response, error, control, states], formats: [png]}
