# yaml-language-server: $schema=../schemas/experiment.schema.json
# The seed tutorial's sliding-mode example: x'' = -x^3 + u + d with d = 1.5·sin(3t) at the
# input (the seed's comment says x' = f(x) + b(x)·u + d, first order, but it simulates
# this second-order plant), x_d = 2, s = ė + 5·e, η = 2, boundary layer φ = 0.1 (sat).
# The reaching condition η > sup|d| = 1.5 holds; |s(0)| = 10, so the layer is reached
# within (10 - 0.1)/(2 - 1.5) = 19.8 s. It gets there after about 4.7 s, just inside the
# seed's 5 s run: run 10 s to see it stay.
version: 1
name: smc-seed-sat
description: >
  The seed's sliding-mode control of x'' = -x^3 + u + d, boundary-layer (sat) switching.
  Against sign switching (smc_seed_sign.yaml), measured: control total variation 33.4
  against 11046 (330× less chattering), reaching time 4.71 s against 4.71 s.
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
  switching: sat
  model: {f: "-x^3", b: "1"}
  sample_time: 0.001
reference:
  - {kind: step, amplitude: 2.0, at: 0.0}
disturbances:
  - {kind: sine, amplitude: 1.5, frequency_hz: 0.477464829275686, enters: input}
simulation: {duration: 10.0, dt: 0.001}
checks:
  - {metric: reaching_time, max: 5.0}
  - {metric: control_total_variation, max: 200}
  - {metric: steady_state_error, max: 0.02}
report: {figures: [response, control, sliding_surface]}
