"""The sampled closed loop of a multi-rate (periodic) controller over one period.

A controller whose law repeats every N ticks of its period h (``period_ticks``, with
``phase_laws()`` the linear law at each tick) closes a periodic loop: x⁺ = Φ_k x at
tick k mod N. It is stable exactly when the monodromy matrix Φ_{N−1}···Φ_1·Φ_0, the
loop's map over N·h, has every eigenvalue inside the unit circle (Floquet theory of
discrete periodic systems; Bittanti & Colaneri, *Periodic Systems*, 2009, ch. 3).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ctrlrun.plants.discretize import DiscretePlant

__all__ = ["is_periodic", "monodromy"]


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
