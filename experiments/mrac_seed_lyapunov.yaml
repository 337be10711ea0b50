# yaml-language-server: $schema=../schemas/experiment.schema.json
# The seed tutorial's MRAC: plant y' = -2·y + 3·u (a = -2, b = 3, unknown to the law),
# reference model y_m' = -5·y_m + 5·r, gains 10, square wave r = sign(sin(0.5·t)). The
# seed calls its update "the MIT rule", but it adapts on e·r and e·y: that is the Lyapunov
# rule, run here. Run 40 s instead of the seed's 10 s, so the gains visibly reach the
# matching values θ* = b_m/b = 5/3 and k* = (a_m - a)/b = -1.
version: 1
name: mrac-seed-lyapunov
description: The seed's MRAC (Lyapunov rule) on a first-order plant, square-wave reference.
plant: {kind: transfer_function, num: [3], den: [1, 2]}
controller:
  kind: mrac
  rule: lyapunov
  reference_model: {a_m: -5, b_m: 5}
  gamma: {theta: 10, k: 10}
  sample_time: 0.001
reference:
  - {kind: square, amplitude: 1.0, period: 12.566370614359172}
simulation: {duration: 40.0, dt: 0.001}
checks:
  - {metric: model_error_final, max: 0.05}
  - {metric: parameter_error_final, max: 0.05}
  - {metric: model_error_max, max: 0.6}
report: {figures: [response, control, model_following, parameter_convergence, lyapunov_function]}
