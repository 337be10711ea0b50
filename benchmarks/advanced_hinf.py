"""bench_advanced.py's H∞ case: the mass-spring-damper under the mixsyn controller.

The seed has no H∞ loop, so the peer is a plain NumPy loop in its style, written here:
K from python-control's ``mixsyn`` on the experiment's weights (computed once, not
timed), discretised by Tustin at 1 ms, applied as u = sat(K(r − y)) to the plant stepped
by forward Euler, with the 5 N load step at 4 s. ctrlrun samples the plant exactly and
removes K's modes above 10·π/h before Tustin, so the two agree to the Euler step's O(h).
"""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np

__all__ = ["EXPERIMENT", "NOTE", "seed_loop"]

EXPERIMENT = Path(__file__).resolve().parents[1] / "experiments" / "hinf_mass_spring_damper.yaml"
NOTE = "no loop in the seed: a plain NumPy Euler loop in its style (written for this benchmark)"

_H = 0.001
_PLANT = control.tf([1.0], [1.0, 0.5, 2.0])
_W1 = control.tf([0.5, 10.0], [1.0, 0.1])
_W2 = control.tf([0.02], [1.0])
_W3 = control.tf([1.0, 50.0], [0.1, 100.0])
_K, _, _ = control.mixsyn(control.ss(_PLANT), _W1, _W2, _W3)
_KD = control.c2d(control.ss(_K), _H, method="tustin")
_A, _B, _C, _D = (np.asarray(m, dtype=float) for m in (_KD.A, _KD.B, _KD.C, _KD.D))


def seed_loop() -> dict[str, np.ndarray]:
    """12 s of the H∞ loop at 1 kHz; t (s), y (m), u (N)."""
    m, b, k = 1.0, 0.5, 2.0
    t = np.arange(0.0, 12.0 + _H / 2, _H)
    x, v = 0.0, 0.0
    xk = np.zeros(_A.shape[0])
    y, u_out = np.empty_like(t), np.empty_like(t)
    for i, ti in enumerate(t):
        e = np.array([1.0 - x])
        u = float(np.clip((_C @ xk + _D @ e)[0], -100.0, 100.0))
        xk = _A @ xk + _B @ e
        load = 5.0 if ti >= 4.0 else 0.0
        y[i], u_out[i] = x, u
        x, v = x + _H * v, v + _H * (u + load - b * v - k * x) / m
    return {"t": t, "y": y, "u": u_out}
