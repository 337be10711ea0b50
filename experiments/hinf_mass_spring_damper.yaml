# yaml-language-server: $schema=../schemas/experiment.schema.json
# Mixed-sensitivity H∞ position control of the mass-spring-damper of
# pid_mass_spring_damper.yaml: the same plant, actuator limits, controller rate, reference
# and 5 N load step. Compare the two with
#   ctrlrun batch experiments/pid_mass_spring_damper.yaml experiments/hinf_mass_spring_damper.yaml
version: 1
name: hinf-mass-spring-damper
description: >
  H∞ loop shaped by mixsyn for m x'' + b x' + k x = u (m = 1 kg, b = 0.5 N·s/m,
  k = 2 N/m): W1 = (0.5 s + 10)/(s + 0.1) keeps |S| below γ/|W1| (1/|W1| is −40 dB at
  low frequency, crosses 0 dB near 11 rad/s and tends to 2, a bound on Ms, above),
  W2 = 0.02 bounds the control effort K·S, W3 = (s + 50)/(0.1 s + 100) rolls |T| off
  above about 50 rad/s. K runs at 1 kHz (Tustin), actuator limited to ±100 N; a 5 N load
  step at t = 4 s. Against the PID: less overshoot and a larger disk margin, but the
  known weakness of S/KS/T designs shows after the load step: K cancels the plant's
  lightly damped poles (−0.25 ± 1.39j rad/s), which stay closed-loop poles, so the load
  response rings at 1.4 rad/s and decays only as e^(−0.25 t).
plant:
  kind: library
  model: mass_spring_damper
  params: {m: 1.0, b: 0.5, k: 2.0}
controller:
  kind: hinf
  weights:
    W1: {num: [0.5, 10.0], den: [1.0, 0.1]}
    W2: {num: [0.02], den: [1.0]}
    W3: {num: [1.0, 50.0], den: [0.1, 100.0]}
  output_limits: [-100, 100]
  sample_time: 0.001
reference:
  - {kind: step, amplitude: 1.0, at: 0.0}
disturbances:
  - {kind: step, amplitude: 5.0, at: 4.0, enters: input}
simulation: {duration: 12.0, dt: 0.001}
checks:
  - {metric: closed_loop_stable}
  - {metric: disk_margin, min: 1.0}
  - {metric: overshoot_percent, max: 5}
  - {metric: settling_time, max: 1.0}
  - {metric: max_abs_control, max: 100}
report: {figures: [response, control, error, sensitivity_weights, bode, nyquist], formats: [png]}
