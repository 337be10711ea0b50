"""bench_advanced.py's gain-schedule case: the drone's 1 m climb at 10 km.

The seed has no gain-schedule loop (its case study is prose), so the peer is a plain
NumPy loop in the seed's style: forward Euler at the controller period, PID with a
backward-difference derivative filter on the measurement, gains from ``np.interp`` of
the altitude; labelled as written here, not the seed's.
"""

from __future__ import annotations

import math

import numpy as np

EXPERIMENT = "experiments/drone_altitude_gain_schedule.yaml"
NOTE = "no loop in the seed: a plain NumPy Euler loop in its style (written for this benchmark)"

_AT = np.array([0.0, 3000.0, 6000.0, 10000.0])
_KP = np.array([683.0, 493.1, 356.0, 230.6])
_KD = np.array([54.6, 39.42, 28.46, 18.43])


def seed_loop() -> dict[str, np.ndarray]:
    """12 s of the scheduled loop (h = 0.01 s); t (s), y (m), u (N)."""
    m, g, c, rho0, scale_height, tau = 1.0, 9.81, 40.0, 1.225, 9208.0, 0.05
    h = 0.01
    t = np.arange(0.0, 12.0 + h / 2, h)
    z, w, thrust = 10000.0, 0.0, 9.81
    integral = derivative = 0.0
    z_prev = z
    kp_prev = float(np.interp(z, _AT, _KP))
    y, u_out = np.empty_like(t), np.empty_like(t)
    for i, ti in enumerate(t):
        r = 10001.0
        d = -2.0 if ti >= 6.0 else 0.0
        kp = float(np.interp(z, _AT, _KP))
        kd = float(np.interp(z, _AT, _KD))
        ki = kp
        tf = kd / kp / 10.0
        integral += (kp_prev - kp) * (r - z)          # bumpless
        derivative = tf / (tf + h) * derivative - kd / (tf + h) * (z - z_prev)
        u = kp * (r - z) + integral + derivative
        integral += ki * h * (r - z)
        kp_prev, z_prev = kp, z
        y[i], u_out[i] = z, u
        rho = rho0 * math.exp(-z / scale_height)
        dz, dw, dthrust = w, (thrust - c * rho * w) / m - g, (u + d - thrust) / tau
        z, w, thrust = z + h * dz, w + h * dw, thrust + h * dthrust
    return {"t": t, "y": y, "u": u_out}
