# yaml-language-server: $schema=../schemas/experiment.schema.json
# The seed's sliding-mode case (see smc_seed_sat.yaml) with η = 5 instead of 2: the
# reaching bound (|s(0)| - φ)/(η - sup|d|) falls from 19.8 s to (10 - 0.1)/(5 - 1.5)
# = 2.83 s (the check holds the run to it), and the residual |s| inside the layer,
# about φ·sup|d|/η, shrinks; the price is a larger control.
version: 1
name: smc-large-eta
description: The seed's sliding-mode case with a larger switching gain (eta = 5) for a faster reaching phase.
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
  eta: 5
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
  - {metric: reaching_time, max: 2.83}
  - {metric: control_total_variation, max: 200}
  - {metric: steady_state_error, max: 0.02}
report: {figures: [response, control, sliding_surface]}
