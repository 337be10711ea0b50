# yaml-language-server: $schema=../schemas/experiment.schema.json
# Load-torque rejection of the KUKA joint cascade (kuka_joint_cascade.yaml's motor and
# loops): the joint holds angle 0 and at t = 0.05 s a 0.2 N·m load-torque step hits it.
# With r = 0 the error integrals are of the load alone: iae = ∫|angle| dt. Its twin
# dc_motor_load_single_pid.yaml is one PID from angle to voltage on the same plant and
# load; the shared metrics iae and itae compare the two (smaller is better).
version: 1
name: dc-motor-load-cascade
description: >
  Load-torque step on the position-held joint, cascaded PID. Against one PID from angle
  to voltage (dc_motor_load_single_pid.yaml), measured: IAE 0.0005 against 0.00286 rad·s,
  peak |angle| 0.00393 against 0.00426 rad.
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
  kind: cascade
  loops:
    - {name: position, measure: angle, kind: pid, kp: 20, kd: 0.2,
       derivative: {filter_time_constant: 0.004}, output_limits: [-10, 10], sample_time: 0.004}
    - {name: velocity, measure: speed, kind: pid, kp: 10, ki: 200, output_limits: [-5, 5],
       sample_time: 0.002}
    - {name: current, measure: current, kind: pid, kp: 1.2, ki: 600,
       output_limits: [-24, 24], sample_time: 0.001}
reference:
  - {kind: step, amplitude: 0.0, at: 0.0}
simulation: {duration: 1.0, dt: 0.001}
checks:
  - {metric: closed_loop_stable}
  - {metric: iae, max: 0.0006}
  - {metric: itae, max: 0.0001}
  - {metric: steady_state_error, min: -0.0001, max: 0.0001}
report: {figures: [response, control, states, cascade_loops], formats: [png]}
