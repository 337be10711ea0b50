"""Exact zero-order-hold discretisation, dead time included.

With ``delay = N·h + m`` (0 ≤ m < h) and a piecewise-constant input, the sampled plant is
``x[k+1] = Φ x[k] + Γ0 u[k−N] + Γ1 u[k−N−1] + γ`` with Φ = e^{Ah},
Γ0 = ∫₀^{h−m} e^{As} ds B and Γ1 = e^{A(h−m)} ∫₀^{m} e^{As} ds B — exact at the samples
(Åström & Wittenmark, *Computer-Controlled Systems*, 3rd ed., sec. 2.3). Past inputs
live in a shift register appended to the state.

A discrete plant (``LinearPlant.dt`` set) is already this model at its own sample time:
Φ = A, Γ0 = B, its dead time the register of N = delay/dt samples, no fractional part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from scipy.linalg import expm

from ctrlrun.errors import NumericalRangeError
from ctrlrun.plants.linear import LinearPlant
from ctrlrun.plants.memo import per_plant
from ctrlrun.sim.ops import Ops

__all__ = ["DiscretePlant", "discretize"]


@dataclass(frozen=True)
class DiscretePlant:
    """A plant sampled at ``h`` (s); state ξ = [x; u[k−1]; …; u[k−N−1]]."""

    Phi: np.ndarray
    Gamma0: np.ndarray
    Gamma1: np.ndarray | None
    gamma: np.ndarray | None
    C: np.ndarray
    D: np.ndarray | None
    delay_steps: int
    h: float
    n_states: int
    n_inputs: int

    traceable: ClassVar[bool] = True
    """Its step can be traced into CasADi (the engine's compiled rollout)."""
    matrices: ClassVar[tuple[str, ...]] = ("Phi", "Gamma0", "Gamma1", "gamma", "C", "D")
    """Fields the compiled rollout takes as inputs: one trace serves every plant alike."""

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    @property
    def n_augmented(self) -> int:
        """Length of ξ: plant states plus the input shift register."""
        return self.n_states + (self.delay_steps + 1) * self.n_inputs

    def initial_state(self, x0: np.ndarray, u0: np.ndarray | None = None) -> np.ndarray:
        """ξ at k = 0: plant state ``x0`` and past inputs ``u0`` (zeros by default)."""
        past = np.zeros(self.n_inputs) if u0 is None else np.asarray(u0, float)
        return np.concatenate([x0, np.tile(past, self.delay_steps + 1)])

    def step(self, xi: Any, u: Any, ops: Ops) -> Any:
        """ξ[k+1] from ξ[k] and the input u[k] applied over [kh, (k+1)h)."""
        n, nu, N = self.n_states, self.n_inputs, self.delay_steps
        x = xi[:n]
        x_next = ops.mv(self.Phi, x) + ops.mv(self.Gamma0, self._latest(xi, u))
        if self.Gamma1 is not None:
            x_next = x_next + ops.mv(self.Gamma1, xi[n + N * nu: n + (N + 1) * nu])
        if self.gamma is not None:
            x_next = x_next + self.gamma
        return ops.vertcat(x_next, u, xi[n: n + N * nu]) if N else ops.vertcat(x_next, u)

    def output(self, xi: Any, ops: Ops) -> Any:
        """y at t_k⁻: C x[k] + D u(t_k⁻ − delay)."""
        n, nu, N = self.n_states, self.n_inputs, self.delay_steps
        y = ops.mv(self.C, xi[:n])
        if self.D is not None:
            y = y + ops.mv(self.D, xi[n + N * nu: n + (N + 1) * nu])
        return y

    def output_after(self, xi: Any, u: Any, ops: Ops) -> Any:
        """y at t_k⁺, once u[k] is applied: C x[k] + D u(t_k⁺ − delay).

        This is the value a step response shows at t_k (MATLAB's ``step`` of a biproper
        plant starts at D); ``output`` is the one the controller measured just before.
        """
        if self.D is None or self.Gamma1 is not None:
            return self.output(xi, ops)
        return ops.mv(self.C, xi[: self.n_states]) + ops.mv(self.D, self._latest(xi, u))

    def _latest(self, xi: Any, u: Any) -> Any:
        """u[k − N]: the input whose delayed copy acts over the end of period k."""
        n, nu, N = self.n_states, self.n_inputs, self.delay_steps
        return u if N == 0 else xi[n + (N - 1) * nu: n + N * nu]

    def augmented(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C) of ξ[k+1] = A ξ + B u, y = C ξ: the same model as one matrix triple."""
        n, nu, N = self.n_states, self.n_inputs, self.delay_steps
        size = self.n_augmented
        A = np.zeros((size, size))
        B = np.zeros((size, nu))
        A[:n, :n] = self.Phi
        if N == 0:
            B[:n] = self.Gamma0
        else:
            A[:n, n + (N - 1) * nu: n + N * nu] = self.Gamma0
        if self.Gamma1 is not None:
            A[:n, n + N * nu:] += self.Gamma1
        B[n: n + nu] = np.eye(nu)
        A[n + nu:, n: n + N * nu] = np.eye(N * nu)
        C = np.zeros((self.n_outputs, size))
        C[:, :n] = self.C
        if self.D is not None:
            C[:, n + N * nu:] = self.D
        return A, B, C


@per_plant
def discretize(plant: LinearPlant, h: float) -> DiscretePlant:
    """Sample ``plant`` exactly at ``h`` (s) with a zero-order hold on its input.

    A discrete plant is returned as it is; it exists only at its own ``dt``.

    Raises
    ------
    ValueError
        For a discrete plant and ``h`` other than its ``dt`` (the spec makes every
        sample time of such a plant equal its dt, so this is a programming error).
    """
    n, nu = plant.n_states, plant.n_inputs
    if plant.dt is not None:
        return _discrete(plant, h)
    steps = plant.delay / h
    N = math.floor(steps + 1e-9)
    m = max(0.0, plant.delay - N * h)
    if m < 1e-12 * max(h, 1.0):
        m = 0.0
    Phi, integral_full = _zoh(plant.A, plant.B, h)
    Gamma1 = None
    if m > 0:
        Phi_rest, Gamma0 = _zoh(plant.A, plant.B, h - m)
        _, integral_m = _zoh(plant.A, plant.B, m)
        Gamma1 = Phi_rest @ integral_m
    else:
        Gamma0 = integral_full
    gamma = None
    if plant.offset is not None:
        gamma = _zoh(plant.A, plant.offset.reshape(-1, 1), h)[1][:, 0]
    D = plant.D if np.any(plant.D) else None
    for array in (Phi, Gamma0, Gamma1, gamma):
        if array is not None:  # the result is shared by every run of this plant (memo)
            array.flags.writeable = False
    return DiscretePlant(Phi, Gamma0, Gamma1, gamma, plant.C, D, N, h, n, nu)


def _discrete(plant: LinearPlant, h: float) -> DiscretePlant:
    """The discrete plant itself as a DiscretePlant at h = its dt."""
    if not math.isclose(h, plant.dt, rel_tol=1e-9):
        raise ValueError(f"a discrete plant with dt = {plant.dt:g} s cannot be sampled at "
                         f"{h:g} s: it runs at its own sample time only")
    steps = round(plant.delay / plant.dt)
    D = plant.D if np.any(plant.D) else None
    gamma = None if plant.offset is None else plant.offset.copy()
    return DiscretePlant(plant.A, plant.B, None, gamma, plant.C, D, steps, h, plant.n_states,
                         plant.n_inputs)


def _zoh(A: np.ndarray, B: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{Aτ}, ∫₀^τ e^{As} ds B) from one block matrix exponential."""
    n, nu = B.shape
    block = np.zeros((n + nu, n + nu))
    block[:n, :n] = A * tau
    block[:n, n:] = B * tau
    with np.errstate(over="ignore", invalid="ignore"):
        try:
            E = expm(block)
        except np.linalg.LinAlgError:
            E = np.full_like(block, np.nan)
    if not np.all(np.isfinite(E)):
        scale = np.max(np.abs(block), initial=0.0)
        raise NumericalRangeError(
            f"the plant cannot be sampled at {tau:g} s: e^(A·{tau:g}) leaves the floating-point "
            f"range (largest entry of A·h is {scale:.3g}); rescale the model or its units",
            stage="discretize")
    return E[:n, :n], E[:n, n:]
