"""The sampled closed loop of a multi-rate (periodic) controller over one period.

A controller whose law repeats every N ticks of its period h (``period_ticks``, with
``phase_laws()`` the linear law at each tick) closes a periodic loop: x⁺ = Φ_k x at
tick k mod N. It is stable exactly when the monodromy matrix Φ_{N−1}···Φ_1·Φ_0, the
loop's map over N·h, has every eigenvalue inside the unit circle (Floquet theory of
discrete periodic systems; Bittanti & Colaneri, *Periodic Systems*, 2009, ch. 3).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ctrlrun.plants.discretize import DiscretePlant
from ctrlrun.plants.linear import LinearPlant

__all__ = ["is_periodic", "loop_plant", "monodromy"]


def is_periodic(controller: Any) -> bool:
    """True for a controller whose law repeats over more than one tick (multi-rate)."""
    return getattr(controller, "period_ticks", 1) > 1


def monodromy(sampled: DiscretePlant, controller: Any) -> np.ndarray:
    """Φ_{N−1}···Φ_0 of the loop of ``sampled`` (every state kept, at the controller's
    period) and a state-measuring periodic ``controller``; state [ξ; ζ]."""
    Ap, Bp, Cp = sampled.augmented()
    Cp = np.vstack([Cp, np.eye(sampled.n_states, sampled.n_augmented)])
    product = None
    for Ac, Bc, Cc, Dc in controller.phase_laws():
        phase = np.block([[Ap + Bp @ Dc @ Cp, Bp @ Cc], [Bc @ Cp, Ac]])
        product = phase if product is None else phase @ product
    return product


def loop_plant(sampled: DiscretePlant, controller: Any, index: int) -> LinearPlant | None:
    """What loop ``index`` of a cascade sees at its own period N·h: the map from its held
    output (the next loop's reference) to its measurement, inner loops closed and running.

    Over one of its periods the inner loops' phases k = 0…N−1 give s⁺ = F_k s + G_k v on
    s = [ξ; ζ_inner]; lifted, s[j+1] = Φ s[j] + Γ v[j] with Φ = F_{N−1}···F_0 and
    Γ = Σ_k F_{N−1}···F_{k+1} G_k: a time-invariant plant at N·h, exact when every inner
    loop's period divides N·h (None otherwise: the lifted plant would still be periodic).
    Outer loops are open (their output is this loop's reference).
    """
    loop = controller.loops[index]
    inner = controller.loops[index + 1:]
    ticks = loop.every
    if any(ticks % other.every for other in inner):
        return None
    Ap, Bp, Cp = sampled.augmented()
    Cm = np.vstack([Cp, np.eye(sampled.n_states, sampled.n_augmented)])
    laws = replace(controller, loops=inner).phase_laws(reference=True) if inner else []
    size = Ap.shape[0] + (laws[0][0].shape[0] if laws else 0)
    Phi, Gamma = np.eye(size), np.zeros((size, 1))
    for k in range(ticks):
        if laws:
            A, B, C, D = laws[k % len(laws)]
            F = np.block([[Ap + Bp @ D[:, :-1] @ Cm, Bp @ C], [B[:, :-1] @ Cm, A]])
            G = np.vstack([Bp @ D[:, -1:], B[:, -1:]])
        else:
            F, G = Ap, Bp
        Phi, Gamma = F @ Phi, F @ Gamma + G
    output = np.zeros((1, size))
    output[0, :Ap.shape[0]] = Cm[loop.measure]
    return LinearPlant(Phi, Gamma, output, np.zeros((1, 1)), np.zeros(size),
                       dt=ticks * controller.sample_time)
