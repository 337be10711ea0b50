# yaml-language-server: $schema=../schemas/experiment.schema.json
# The seed's drone-altitude case study, done as a gain schedule. Thrust lag tau, drag
# c·rho·w with the air density falling with altitude, rho = rho0·exp(-z/H) (H fitted to
# the ISA density at 10 km, 0.4135 kg/m³). The plant's gain rises as the air thins, so
# the sea-level PID (kp = ki = 683, kd = 54.6) loses gain margin: 12.0 dB at 0 m, 3.1 dB at
# 10 km (the "fixed" columns of the frozen-point table). The schedule scales the gains
# with rho at four altitudes and keeps GM > 8 dB at every one (about 12 dB). The run
# climbs 1 m from hover at 10 km, then takes a 2 N downward gust, on the gains the
# schedule gives there (the sea-level gains there: GM 3.1 dB, PM 12°, 17 % overshoot).
version: 1
name: drone-altitude-gain-schedule
description: Altitude hold at 10 km on gains scheduled over barometric altitude.
plant:
  kind: nonlinear
  states: {z: 10000.0, w: 0.0, T: 9.81}
  inputs: [u]
  params: {m: 1.0, g: 9.81, c: 40.0, rho0: 1.225, H: 9208.0, tau: 0.05}
  equations:
    z: w
    w: (T - c*rho0*exp(-z/H)*w)/m - g
    T: (u - T)/tau
  outputs: {z: z}
  equilibrium: {x: {z: 10000, w: 0, T: 9.81}, u: {u: 9.81}}
controller:
  kind: gain_schedule
  variable: z
  compare_at: 0          # the unscheduled sea-level PID the table compares with
  points:
    - {at: 0, kp: 683.0, ki: 683.0, kd: 54.6}
    - {at: 3000, kp: 493.1, ki: 493.1, kd: 39.42}
    - {at: 6000, kp: 356.0, ki: 356.0, kd: 28.46}
    - {at: 10000, kp: 230.6, ki: 230.6, kd: 18.43}
  derivative: {on: measurement, filter_coefficient: 10}
  sample_time: 0.01
reference:
  - {kind: step, amplitude: 10001.0, at: 0.0}
disturbances:
  - {kind: step, amplitude: -2.0, at: 6.0, enters: input}
simulation: {duration: 12.0, dt: 0.01}
checks:
  - {metric: closed_loop_stable}
  - {metric: schedule_min_gain_margin_db, min: 8}
  - {metric: gain_margin_db, min: 8}
  - {metric: phase_margin_deg, min: 45}
  - {metric: overshoot_percent, max: 15}
  - {metric: settling_time, max: 3}
report: {figures: [response, control, pid_terms, bode], formats: [png]}
