# yaml-language-server: $schema=../schemas/experiment.schema.json
# The seed's KUKA LBR iiwa joint: position PD at 250 Hz, velocity PI at 500 Hz, current PI
# at 1 kHz on the 3-state armature-controlled DC motor (angle, speed, current; input:
# voltage), a 1 rad position step and at t = 0.5 s a 0.2 N·m load-torque step. The motor
# is written out (kind: nonlinear, linear equations) so the load torque, which enters the
# speed equation and not the voltage input, can be modelled; at t < t_load it is the
# library dc_motor with L set. Loop design (closed form, continuous): current PI zero at
# R/L = 500 rad/s cancels the electrical pole, crossover kp/L = 600 rad/s; velocity PI
# crossover kp·Kt/J = 100 rad/s, zero at 20 rad/s; position P 20 rad/s (speed limit
# 10 rad/s, current limit 5 A, voltage limit 24 V). dc_motor_single_pid.yaml is one PID
# from angle to voltage on the same plant and load, for comparison.
version: 1
name: kuka-joint-cascade
description: Cascaded multi-rate PID (position 250 Hz, velocity 500 Hz, current 1 kHz).
plant:
  kind: nonlinear
  states: {angle: 0.0, speed: 0.0, current: 0.0}
  inputs: [voltage]
  params: {J: 0.01, b: 0.001, Kt: 0.1, Ke: 0.1, R: 1.0, L: 0.002, T_load: 0.2, t_load: 0.5}
  equations:
    angle: speed
    speed: (Kt*current - b*speed - T_load*(1 + sign(t - t_load))/2)/J
    current: (voltage - R*current - Ke*speed)/L
  outputs: {angle: angle}
controller:
  kind: cascade
  loops:
    - {name: position, measure: angle, kind: pid, kp: 20, kd: 0.2,
       derivative: {filter_time_constant: 0.004}, output_limits: [-10, 10], sample_time: 0.004}
    - {name: velocity, measure: speed, kind: pid, kp: 10, ki: 200, output_limits: [-5, 5],
       sample_time: 0.002}
    - {name: current, measure: current, kind: pid, kp: 1.2, ki: 600,
       output_limits: [-24, 24], sample_time: 0.001}
reference:
  - {kind: step, amplitude: 1.0, at: 0.0}
simulation: {duration: 1.0, dt: 0.001}
checks:
  - {metric: closed_loop_stable}
  - {metric: lyapunov_stable}
  - {metric: rise_time, max: 0.2}
  - {metric: overshoot_percent, max: 20}
  - {metric: steady_state_error, min: -0.001, max: 0.001}
  - {metric: iae, max: 0.17}
report: {figures: [response, control, states, cascade_loops], formats: [png]}
