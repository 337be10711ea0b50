# yaml-language-server: $schema=../schemas/experiment.schema.json
# The seed's sliding-mode case (see smc_seed_sat.yaml) with ideal switching, sw = sign(s):
# the state reaches the surface as fast, but u switches between about ±2 around its
# equivalent value at the 1 kHz sample rate (chattering). The check on
# control_total_variation, Σ|u[k+1] - u[k]|, asserts that chattering: compare smc_seed_sat.
version: 1
name: smc-seed-sign
description: >
  The seed's sliding-mode control with ideal (sign) switching, which chatters at the
  sample rate. Against the boundary layer (smc_seed_sat.yaml), measured: control total
  variation 11046 against 33.4, reaching time 4.71 s against 4.71 s.
plant:
  kind: nonlinear
  states: {x: 0.0, x_dot: 0.0}
  inputs: [u]
  equations: {x: x_dot, x_dot: "-x^3 + u"}
  outputs: {y: x}
  equilibrium: {x: {x: 0, x_dot: 0}, u: {u: 0}}
controller:
  kind: sliding_mode
  lambda: 5
  eta: 2
  boundary_layer: 0.1
  switching: sign
  model: {f: "-x^3", b: "1"}
  sample_time: 0.001
reference:
  - {kind: step, amplitude: 2.0, at: 0.0}
disturbances:
  - {kind: sine, amplitude: 1.5, frequency_hz: 0.477464829275686, enters: input}
simulation: {duration: 10.0, dt: 0.001}
checks:
  - {metric: reaching_time, max: 5.0}
  - {metric: control_total_variation, min: 1000}
  - {metric: steady_state_error, max: 0.02}
report: {figures: [response, control, sliding_surface]}
