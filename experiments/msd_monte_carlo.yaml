# yaml-language-server: $schema=../schemas/experiment.schema.json
# A robustness question as one file: does the seed PID on the mass-spring-damper keep a
# phase margin of at least 45° when m, b and k are each off by up to ±20 %? 1000 plants
# drawn uniformly around the nominal (m = 1 kg, b = 0.5 N·s/m, k = 2 N/m), each drawn
# from SeedSequence([0, index]); the verdict is the fraction of plants that pass.
# Margins are of the loop as it runs (sampled at 1 kHz, derivative filtered).
version: 1
name: msd-monte-carlo
description: >
  Monte Carlo of PID position control of m x'' + b x' + k x = u (Kp = 15, Ki = 8, Kd = 3,
  actuator ±100 N, 1 kHz) with m, b and k uniform within ±20 % of nominal.
plant:
  kind: library
  model: mass_spring_damper
  params: {m: 1.0, b: 0.5, k: 2.0}
controller:
  kind: pid
  kp: 15
  ki: 8
  kd: 3
  derivative: {on: measurement, filter_time_constant: 0.01}
  setpoint_weight: {b: 1.0}
  output_limits: [-100, 100]
  anti_windup: clamping
  sample_time: 0.001
reference:
  - {kind: step, amplitude: 1.0, at: 0.0}
disturbances:
  - {kind: step, amplitude: 5.0, at: 4.0, enters: input}
simulation: {duration: 12.0, dt: 0.001}
checks:
  - {metric: closed_loop_stable}
  - {metric: phase_margin_deg, min: 45}
report: {figures: [response, control], formats: [png], variants: none}
sweep:
  samples: 1000
  seed: 0
  parameters:
    plant.params.m: {relative: 0.2}
    plant.params.b: {relative: 0.2}
    plant.params.k: {relative: 0.2}
