"""A ``kind: trajectory`` reference sampled with its exact first and second derivatives.

Waypoints: on each segment [t_a, t_b] of length T, q(s) = Σ a_i s^i (s = t − t_a, i ≤ 5)
with the six boundary conditions q, q̇, q̈ at both ends; the closed form is that of
Biagiotti & Melchiorri, *Trajectory Planning for Automatic Machines and Robots* (2008),
§2.1.7. Table: SciPy's clamped ``CubicSpline`` and its derivatives.
"""

from __future__ import annotations

import numpy as np

from ctrlrun.spec.trajectory import Trajectory

__all__ = ["quintic_coefficients", "trajectory_values"]


def quintic_coefficients(duration: float, start: tuple[float, float, float],
                         end: tuple[float, float, float]) -> np.ndarray:
    """[a0 … a5] of the quintic over ``duration`` (s) from ``start`` to ``end``, each
    (position, velocity, acceleration)."""
    T = duration
    (q0, v0, acc0), (q1, v1, acc1) = start, end
    h = q1 - q0
    return np.array([
        q0, v0, acc0 / 2,
        (20 * h - (8 * v1 + 12 * v0) * T - (3 * acc0 - acc1) * T**2) / (2 * T**3),
        (-30 * h + (14 * v1 + 16 * v0) * T + (3 * acc0 - 2 * acc1) * T**2) / (2 * T**4),
        (12 * h - 6 * (v1 + v0) * T + (acc1 - acc0) * T**2) / (2 * T**5),
    ])


def trajectory_values(signal: Trajectory, t: np.ndarray) -> np.ndarray:
    """Rows q, q̇, q̈ of ``signal`` at times ``t`` (s): 3 × len(t)."""
    if signal.table is not None:
        return _spline(np.asarray(signal.table, dtype=float), t)
    points = [(*point, 0.0, 0.0)[:4] for point in signal.waypoints or []]
    times = np.array([point[0] for point in points])
    out = np.zeros((3, t.size))
    out[0] = np.where(t < times[0], points[0][1], points[-1][1])
    segment = np.searchsorted(times, t, side="right") - 1
    for k in range(len(points) - 1):
        inside = (segment == k) & (t <= times[-1])
        if not inside.any():
            continue
        a = quintic_coefficients(times[k + 1] - times[k], points[k][1:], points[k + 1][1:])
        s = t[inside] - times[k]
        out[0, inside] = np.polynomial.polynomial.polyval(s, a)
        out[1, inside] = np.polynomial.polynomial.polyval(s, a[1:] * np.arange(1, 6))
        out[2, inside] = np.polynomial.polynomial.polyval(s, a[2:] * np.arange(2, 6)
                                                          * np.arange(1, 5))
    return out


def _spline(table: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The clamped cubic spline through ``table``'s [t, q] rows, held outside its times."""
    from scipy.interpolate import CubicSpline

    times, values = table[:, 0], table[:, 1]
    spline = CubicSpline(times, values, bc_type="clamped")
    inside = (t >= times[0]) & (t <= times[-1])
    out = np.zeros((3, t.size))
    out[0] = np.where(t < times[0], values[0], values[-1])
    clipped = t[inside]
    for order in range(3):
        out[order, inside] = spline(clipped, order)
    return out
