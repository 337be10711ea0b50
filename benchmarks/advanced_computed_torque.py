"""Computed torque on the two-link arm: the case bench_advanced.py times against a seed loop.

EXPERIMENT is ctrlrun's run (experiments/computed_torque_arm.yaml: exact model, Kp = 100,
Kd = 20 per joint, 1 kHz, 5 s, quintic rest-to-rest joint paths). The seed tutorial states
the law (τ = M(q)v + C(q, q̇)q̇ + g(q)) but has no loop for it, so ``seed_loop`` is NOT the
seed's code: it is a plain NumPy loop in the seed's style (explicit Euler at dt = 1 ms, one
Python iteration per step, the arm's M, C, g written out by hand from Spong et al. 2006
§7.4.1 with uniform 1 kg, 1 m links), for the same case. See NOTE for how its answer
compares.

Run alone (checks the loop and prints its error): .venv/bin/python
benchmarks/advanced_computed_torque.py
"""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path

import numpy as np

__all__ = ["EXPERIMENT", "NOTE", "OUTPUT", "seed_loop"]

EXPERIMENT = Path(__file__).resolve().parents[1] / "experiments" / "computed_torque_arm.yaml"
OUTPUT = "y1"  # the first output in seed_loop()'s record
NOTE = ("computed torque: the seed has no loop for it; the peer is a plain NumPy Euler loop "
        "in the seed's style written for this case (labelled so), not the seed's code. It "
        "integrates by explicit Euler where ctrlrun takes RK4 steps, so joint angles agree "
        "to O(dt) (5e-4 rad measured, references to 1e-14) and tracking errors are of the "
        "same order (3e-4 to 4e-4 rad against ctrlrun's 1e-4 to 4e-4), not equal")

# The experiment's numbers (experiments/computed_torque_arm.yaml), restated for the loop.
_DT, _DURATION = 0.001, 5.0
_KP, _KD = np.array([100.0, 100.0]), np.array([20.0, 20.0])
_M1 = _M2 = 1.0
_L1 = _L2 = 1.0
_LC1, _LC2 = _L1 / 2, _L2 / 2
_I1, _I2 = _M1 * _L1**2 / 12, _M2 * _L2**2 / 12
_G = 9.81
_WAYPOINTS = (((0.5, 0.0), (2.0, 1.2), (3.5, 0.3), (4.5, 0.3)),
              ((0.5, 0.0), (2.0, -1.0), (3.5, 0.8), (4.5, 0.8)))


def _quintic(points: tuple[tuple[float, float], ...], t: float) -> tuple[float, float, float]:
    """q, q̇, q̈ of the rest-to-rest quintic q_a + Δq·(10τ³ − 15τ⁴ + 6τ⁵) at t (s)."""
    if t < points[0][0]:
        return points[0][1], 0.0, 0.0
    for (ta, qa), (tb, qb) in pairwise(points):
        if ta <= t < tb:
            T, dq = tb - ta, qb - qa
            s = (t - ta) / T
            return (qa + dq * (10 * s**3 - 15 * s**4 + 6 * s**5),
                    dq / T * (30 * s**2 - 60 * s**3 + 30 * s**4),
                    dq / T**2 * (60 * s - 180 * s**2 + 120 * s**3))
    return points[-1][1], 0.0, 0.0


def _arm(q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M(q), C(q, q̇), g(q) of the planar elbow arm (Spong et al. 2006, §7.4.1)."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m11 = _M1 * _LC1**2 + _M2 * (_L1**2 + _LC2**2 + 2 * _L1 * _LC2 * c2) + _I1 + _I2
    m12 = _M2 * (_LC2**2 + _L1 * _LC2 * c2) + _I2
    m22 = _M2 * _LC2**2 + _I2
    h = -_M2 * _L1 * _LC2 * s2
    C = np.array([[h * dq[1], h * (dq[0] + dq[1])], [-h * dq[0], 0.0]])
    g = np.array([(_M1 * _LC1 + _M2 * _L1) * _G * np.cos(q[0])
                  + _M2 * _LC2 * _G * np.cos(q[0] + q[1]),
                  _M2 * _LC2 * _G * np.cos(q[0] + q[1])])
    return np.array([[m11, m12], [m12, m22]]), C, g


def seed_loop() -> dict[str, np.ndarray]:
    """The case as a seed-style Euler loop: t, references r1, r2, joint angles y1, y2 and
    torques u1, u2 on the 1 ms grid (u held over each step)."""
    t = np.arange(round(_DURATION / _DT) + 1) * _DT
    q, dq = np.zeros(2), np.zeros(2)
    r, y, u = (np.zeros((2, t.size)) for _ in range(3))
    for i in range(len(t)):
        desired = [_quintic(points, t[i]) for points in _WAYPOINTS]
        q_d, dq_d, ddq_d = (np.array(column) for column in zip(*desired, strict=True))
        v = ddq_d + _KD * (dq_d - dq) + _KP * (q_d - q)
        M, C, g = _arm(q, dq)
        tau = M @ v + C @ dq + g
        r[:, i], y[:, i], u[:, i] = q_d, q, tau
        ddq = np.linalg.solve(M, tau - C @ dq - g)
        q, dq = q + _DT * dq, dq + _DT * ddq
    return {"t": t, "r1": r[0], "r2": r[1], "y1": y[0], "y2": y[1], "u1": u[0], "u2": u[1]}


if __name__ == "__main__":
    loop = seed_loop()
    for k in (1, 2):
        error = np.abs(loop[f"r{k}"] - loop[f"y{k}"])
        print(f"seed-style loop, joint {k}: tracking error max {error.max():.3g} rad")
