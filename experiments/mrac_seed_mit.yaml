# yaml-language-server: $schema=../schemas/experiment.schema.json
# The seed tutorial's MRAC case (plant y' = -2·y + 3·u, model y_m' = -5·y_m + 5·r, gains
# 10, square wave r = sign(sin(0.5·t)), 40 s) adapted by the true MIT rule: the gradient
# of e²/2 through the sensitivities φ_r, φ_y (r and y filtered by 5/(s + 5)), which the
# seed's loop (labelled "MIT rule") does not compute. At this small γ·r² it converges as
# well; see mrac_mit_large_reference.yaml for where it does not.
version: 1
name: mrac-seed-mit
description: The seed's MRAC case adapted by the true MIT rule (gradient through sensitivities).
plant: {kind: transfer_function, num: [3], den: [1, 2]}
controller:
  kind: mrac
  rule: mit
  reference_model: {a_m: -5, b_m: 5}
  gamma: {theta: 10, k: 10}
  sample_time: 0.001
reference:
  - {kind: square, amplitude: 1.0, period: 12.566370614359172}
simulation: {duration: 40.0, dt: 0.001}
checks:
  - {metric: model_error_final, max: 0.05}
  - {metric: parameter_error_final, max: 0.05}
  - {metric: model_error_max, max: 1.0}
report: {figures: [response, control, model_following, parameter_convergence, lyapunov_function]}
