# yaml-language-server: $schema=../schemas/experiment.schema.json
# The seed's MRAC case (see mrac_seed_lyapunov.yaml) with a square wave of ±5 instead of
# ±1: γ·r² = 250. The Lyapunov rule's V' = a_m·e² ≤ 0 does not depend on the amplitude:
# the gains still reach θ* = 5/3, k* = -1 and the error stays small. The sampled
# adaptation's h·|b|·γ·max(r², y²) ≈ 0.8 is below 1, where forward Euler keeps the argument.
# mrac_mit_large_reference.yaml runs the MIT rule on the same case.
version: 1
name: mrac-lyapunov-large-reference
description: MRAC (Lyapunov rule) with a ±5 square wave, where the MIT rule drifts; it stays stable.
plant: {kind: transfer_function, num: [3], den: [1, 2]}
controller:
  kind: mrac
  rule: lyapunov
  reference_model: {a_m: -5, b_m: 5}
  gamma: {theta: 10, k: 10}
  sample_time: 0.001
reference:
  - {kind: square, amplitude: 5.0, period: 12.566370614359172}
simulation: {duration: 40.0, dt: 0.001}
checks:
  - {metric: model_error_final, max: 0.01}
  - {metric: parameter_error_final, max: 0.01}
  - {metric: model_error_max, max: 5.0}
report: {figures: [response, control, model_following, parameter_convergence, lyapunov_function]}
