# yaml-language-server: $schema=../schemas/experiment.schema.json
# The seed tutorial's first example as one sweep: proportional control of G(s) = 1/(s + 1)
# for Kp in {0.5, 1, 2, 5}. P control leaves an offset: the closed loop settles at
# Kp/(1 + Kp) = 0.333, 0.5, 0.667, 0.833 (final-value theorem), never at 1.
version: 1
name: p-first-order-sweep
description: Proportional control of 1/(s + 1), unit setpoint step, Kp swept over 0.5, 1, 2, 5.
plant: {kind: transfer_function, num: [1], den: [1, 1]}
controller: {kind: pid, kp: 1, sample_time: 0.01}
simulation: {duration: 10.0, dt: 0.01}
checks:
  - {metric: overshoot_percent, max: 0.5}
  - {metric: steady_state_error, min: 0.1, max: 0.7}  # an offset remains: 1/(1 + Kp)
  - {metric: closed_loop_stable}
report: {figures: [response, control], formats: [png], variants: none}
sweep:
  parameters:
    controller.kp: [0.5, 1, 2, 5]
