# yaml-language-server: $schema=../schemas/experiment.schema.json
# One PID from angle to voltage at 1 kHz on the KUKA joint's motor, the twin of
# dc_motor_load_cascade.yaml (same plant, 0.2 N·m load-torque step at t = 0.05 s, r = 0).
# Design (continuous, closed form): the motor is Kt/(s·((J s + b)(L s + R) + Kt·Ke)) ≈
# 9.09/(s·(0.909 s + 1)(0.002 s + 1)). The PID in series form 22·(1 + 1/(0.05 s))·(0.909 s
# + 1) cancels the mechanical pole and puts the integral zero at 20 rad/s: the loop is
# ≈ 200·(s + 20)/(s²·(0.002 s + 1)), crossover near 200 rad/s (the cascade's velocity
# loop's is 100 rad/s). Parallel form: kp = 22·(1 + 0.909/0.05) = 422, ki = 22/0.05 =
# 440, kd = 22·0.909 = 20 (zeros of 20 s² + 422 s + 440: −1.1 and −20 rad/s). The load
# is rejected through the integral of the whole position loop.
version: 1
name: dc-motor-load-single-pid
description: >
  Load-torque step on the position-held joint, one PID (angle to voltage). Against the
  cascade (dc_motor_load_cascade.yaml), measured: IAE 0.00286 against 0.0005 rad·s, peak
  |angle| 0.00426 against 0.00393 rad.
plant:
  kind: nonlinear
  states: {angle: 0.0, speed: 0.0, current: 0.0}
  inputs: [voltage]
  params: {J: 0.01, b: 0.001, Kt: 0.1, Ke: 0.1, R: 1.0, L: 0.002, T_load: 0.2, t_load: 0.05}
  equations:
    angle: speed
    speed: (Kt*current - b*speed - T_load*(1 + sign(t - t_load))/2)/J
    current: (voltage - R*current - Ke*speed)/L
  outputs: {angle: angle}
controller:
  kind: pid
  kp: 422
  ki: 440
  kd: 20
  derivative: {filter_time_constant: 0.001}
  output_limits: [-24, 24]
  sample_time: 0.001
reference:
  - {kind: step, amplitude: 0.0, at: 0.0}
simulation: {duration: 1.0, dt: 0.001}
checks:
  - {metric: closed_loop_stable}
  - {metric: phase_margin_deg, min: 40}
  # The comparison with dc_motor_load_cascade.yaml (iae <= 0.0006, itae <= 0.0001): the
  # one PID's load error is about 5.7 times larger in iae and still -1.9 mrad at 1 s (the
  # mechanical pole at -1.1 rad/s its derivative zero cancels stays in the load response).
  - {metric: iae, min: 0.0025, max: 0.0032}
  - {metric: itae, min: 0.0012, max: 0.0015}
report: {figures: [response, control, states], formats: [png]}
