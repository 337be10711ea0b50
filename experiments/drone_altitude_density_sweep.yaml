# yaml-language-server: $schema=../schemas/experiment.schema.json
# The seed tutorial's drone story: altitude-hold PID gains designed at sea level, flown
# higher up where the air is thinner. Less drag raises the plant's gain at the crossover,
# so the loop's gain margin shrinks: sampled loop 12.0 dB (PM 67°) at rho = 1.225 kg/m³,
# 9.2 dB at 0.9, 5.8 dB at 0.6, 3.1 dB (PM 12°) at 0.4135 (ISA, 10 km). The seed's fix
# is gain scheduling (a gain margin > 8 dB at every altitude); these fixed gains fail it
# above about 3 km, and drone_altitude_gain_schedule.yaml meets it everywhere.
# Plant: altitude z (m), climb rate w (m/s), thrust per unit mass T (m/s²) with a 50 ms
# motor lag; drag c·rho·w (c = 40 m³/(kg·s) per unit mass); hover at T = g.
version: 1
name: drone-altitude-density-sweep
description: Fixed altitude-hold PID gains from sea level (rho = 1.225) to 10 km (rho = 0.4135).
plant:
  kind: nonlinear
  states: {z: 0, w: 0, T: 9.81}
  inputs: [u]
  params: {m: 1, g: 9.81, c: 40, rho: 1.225, tau: 0.05}
  equations:
    z: "w"
    w: "(T - c*rho*w)/m - g"
    T: "(u - T)/tau"
  outputs: {y: "z"}
  equilibrium: {x: {z: 0, w: 0, T: 9.81}, u: {u: 9.81}}
controller:
  kind: pid
  kp: 683
  ki: 683
  kd: 54.6
  derivative: {on: measurement, filter_coefficient: 10}
  sample_time: 0.01
reference:
  - {kind: step, amplitude: 1.0, at: 0.5}
simulation: {duration: 10.0, dt: 0.01}
checks:
  - {metric: closed_loop_stable}
  - {metric: gain_margin_db, min: 2.5}  # the seed asks > 8 dB: only rho >= 0.9 meets it
  - {metric: phase_margin_deg, min: 10}
report: {figures: [response, control], formats: [png], variants: none}
sweep:
  parameters:
    plant.params.rho: [1.225, 0.9, 0.6, 0.4135]
