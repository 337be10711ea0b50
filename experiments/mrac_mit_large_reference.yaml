# yaml-language-server: $schema=../schemas/experiment.schema.json
# What the MIT rule is known for: at a large γ·r² (here γ = 10, r = ±5, γ·r² = 250) it has
# no stability guarantee. On this plant the gains drift without bound along θ̂ + k̂ ≈ θ* + k*
# (θ̂ ≈ 120 at 40 s, growing; the continuous loop shows the same drift), and every reference
# switch gives a burst of |y - y_m| of tens. The checks assert that drift and those bursts
# (the run is green because it shows the failure); the Lyapunov rule on the same case is
# mrac_lyapunov_large_reference.yaml. Run longer and the drift takes the sampled loop past
# its stability limit (k̂ below about -666 at h = 1 ms) and the run diverges (exit 3).
version: 1
name: mrac-mit-large-reference
description: MRAC by the MIT rule with a ±5 square wave, where its gains drift without bound.
plant: {kind: transfer_function, num: [3], den: [1, 2]}
controller:
  kind: mrac
  rule: mit
  reference_model: {a_m: -5, b_m: 5}
  gamma: {theta: 10, k: 10}
  sample_time: 0.001
reference:
  - {kind: square, amplitude: 5.0, period: 12.566370614359172}
simulation: {duration: 40.0, dt: 0.001}
checks:
  - {metric: parameter_error_final, min: 50}
  - {metric: model_error_max, min: 20}
report: {figures: [response, control, model_following, parameter_convergence, lyapunov_function]}
