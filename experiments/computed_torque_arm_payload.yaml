# yaml-language-server: $schema=../schemas/experiment.schema.json
# computed_torque_arm.yaml with a payload the controller does not know of: a 0.5 kg point
# mass at the tip of link 2 (+50 % of its 1 kg). The plant's link 2 with it: m2 = 1.5 kg,
# centre of mass lc2 = (1·0.5 + 0.5·1)/1.5 = 0.6667 m, inertia about it
# I2 = 1/12 + 1·(0.5 − 0.6667)² + 0.5·(1 − 0.6667)² = 0.1667 kg·m². The controller's
# model (model_params) keeps the bare link: m2 = 1, lc2 = 0.5, I2 = 1/12. The cancellation
# is no longer exact: the error dynamics are ë + Kd·ė + Kp·e = M̂⁻¹·(ΔM·q̈ + ΔC·q̇ + Δg),
# a bounded disturbance (Spong et al. 2006, §8.4): the error grows by orders of magnitude
# over the exact model's and stays bounded. Most of it is the unmodelled gravity moment on
# joint 2, 0.5·g·l2 = 4.9 N·m at cos(q1 + q2) = 1: through M̂22⁻¹ ≈ 3 1/(kg·m²) that is a
# ~15 rad/s² disturbance against Kp = 100 1/s², ~0.15 rad held off by the PD part alone.
# Joint 1 stays near 0.04 rad (joint PD: 0.28 rad); joint 2 comes near joint PD's error.
# Integral action or adaptation (mrac) is what removes such an offset.
version: 1
name: computed-torque-arm-payload
description: >-
  Computed torque on the two-link arm carrying an unmodelled 0.5 kg tip payload (+50 % on
  link 2): the model mismatch leaves a larger but bounded tracking error.
plant:
  kind: library
  model: two_link_arm
  params: {m2: 1.5, lc2: 0.666667, I2: 0.166667}
controller:
  kind: computed_torque
  kp: [100, 100]
  kd: [20, 20]
  model_params: {m2: 1.0, lc2: 0.5, I2: 0.0833333}
  sample_time: 0.001
reference:
  - {kind: trajectory, channel: 1, waypoints: [[0.5, 0.0], [2.0, 1.2], [3.5, 0.3], [4.5, 0.3]]}
  - {kind: trajectory, channel: 2, waypoints: [[0.5, 0.0], [2.0, -1.0], [3.5, 0.8], [4.5, 0.8]]}
simulation: {duration: 5.0, dt: 0.001}
checks:
  - {metric: closed_loop_stable}
  - {metric: y1.tracking_error_max, max: 0.06}
  - {metric: y2.tracking_error_max, max: 0.3}
report: {figures: [response, error, control, states], formats: [png]}
