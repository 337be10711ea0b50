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

import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from scipy.linalg import expm

from ctrlrun.errors import NumericalRangeError
from ctrlrun.plants.linear import LinearPlant
from ctrlrun.plants.memo import per_plant
from ctrlrun.sim.ops import Ops

__all__ = ["DiscretePlant", "augmented_matrices", "discretize", "discretize_many",
           "split_delay"]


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
        return augmented_matrices(self.Phi, self.Gamma0, self.Gamma1, self.C, self.D,
                                  self.delay_steps)


def augmented_matrices(Phi: np.ndarray, Gamma0: np.ndarray, Gamma1: np.ndarray | None,
                       C: np.ndarray, D: np.ndarray | None, delay_steps: int
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``DiscretePlant.augmented`` of the given matrices, or of stacks of them (leading
    axes: one loop each), so that a batch of plants gets the same values."""
    batch, (n, nu), N = Phi.shape[:-2], Gamma0.shape[-2:], delay_steps
    size = n + (N + 1) * nu
    A = np.zeros((*batch, size, size))
    B = np.zeros((*batch, size, nu))
    A[..., :n, :n] = Phi
    if N == 0:
        B[..., :n, :] = Gamma0
    else:
        A[..., :n, n + (N - 1) * nu: n + N * nu] = Gamma0
    if Gamma1 is not None:
        A[..., :n, n + N * nu:] += Gamma1
    B[..., n: n + nu, :] = np.eye(nu)
    A[..., n + nu:, n: n + N * nu] = np.eye(N * nu)
    augmented_C = np.zeros((*batch, C.shape[-2], size))
    augmented_C[..., :n] = C
    if D is not None:
        augmented_C[..., n + N * nu:] = D
    return A, B, augmented_C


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
    N, m = split_delay(plant.delay, h)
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
    D = _feedthrough(plant.D)
    for array in (Phi, Gamma0, Gamma1, gamma):
        if array is not None:  # the result is shared by every run of this plant (memo)
            array.flags.writeable = False
    return DiscretePlant(Phi, Gamma0, Gamma1, gamma, plant.C, D, N, h, n, nu)


def discretize_many(plants: Sequence[LinearPlant], h: float | Sequence[float]
                    ) -> list[DiscretePlant | None]:
    """``discretize(plant, h)`` of each plant (``h`` one sample time, s, or one each),
    the exponentials of plants alike in size stacked into one ``expm`` call.

    Equal to ``discretize`` value for value; a plant with a fractional sample of dead
    time, or a discrete one, is sampled by ``discretize`` itself. None where ``discretize``
    would raise NumericalRangeError (e^(Ah) out of the floating-point range): its caller
    calls ``discretize`` for that plant to get the error.
    """
    steps = np.broadcast_to(np.asarray(h, float), (len(plants),))
    result: list[DiscretePlant | None] = [None] * len(plants)
    groups: dict[tuple[int, int, bool], list[int]] = {}
    whole = {}  # the dead time in whole samples
    for i, (plant, tau) in enumerate(zip(plants, steps.tolist(), strict=True)):
        whole[i], m = split_delay(plant.delay, tau)
        if plant.dt is not None or m > 0:
            with contextlib.suppress(NumericalRangeError):
                result[i] = discretize(plant, tau)
            continue
        groups.setdefault((plant.n_states, plant.n_inputs, plant.offset is not None),
                          []).append(i)
    for (_, _, offset), members in groups.items():
        tau = steps[members]
        Phi, Gamma0, finite = zoh_many(np.stack([plants[i].A for i in members]),
                                       np.stack([plants[i].B for i in members]), tau)
        gamma = None
        if offset:
            _, offset_integral, offset_finite = zoh_many(
                np.stack([plants[i].A for i in members]),
                np.stack([plants[i].offset.reshape(-1, 1) for i in members]), tau)
            gamma, finite = offset_integral[..., 0], finite & offset_finite
        for arrays in (Phi, Gamma0, gamma):
            if arrays is not None:
                arrays.flags.writeable = False
        for j, (i, h_j) in enumerate(zip(members, tau.tolist(), strict=True)):
            if finite[j]:
                plant = plants[i]
                D = _feedthrough(plant.D)
                result[i] = DiscretePlant(Phi[j], Gamma0[j], None,
                                          None if gamma is None else gamma[j], plant.C, D,
                                          whole[i], h_j, plant.n_states, plant.n_inputs)
    return result


def _feedthrough(D: np.ndarray) -> np.ndarray | None:
    """``D``, or None where it is all zero (no feedthrough). ``count_nonzero`` as
    ``ndarray.any`` decides (NaN counts, -0.0 does not) at a third of its cost on a 1×1:
    a sweep samples thousands of plants."""
    return D if np.count_nonzero(D) else None


def split_delay(delay: float, h: float) -> tuple[int, float]:
    """(N, m): the dead time as N whole samples of ``h`` and a fraction m (s), 0 ≤ m < h."""
    N = math.floor(delay / h + 1e-9)
    m = max(0.0, delay - N * h)
    return N, 0.0 if m < 1e-12 * max(h, 1.0) else m


def _discrete(plant: LinearPlant, h: float) -> DiscretePlant:
    """The discrete plant itself as a DiscretePlant at h = its dt."""
    if not math.isclose(h, plant.dt, rel_tol=1e-9):
        raise ValueError(f"a discrete plant with dt = {plant.dt:g} s cannot be sampled at "
                         f"{h:g} s: it runs at its own sample time only")
    steps = round(plant.delay / plant.dt)
    D = _feedthrough(plant.D)
    gamma = None if plant.offset is None else plant.offset.copy()
    return DiscretePlant(plant.A, plant.B, None, gamma, plant.C, D, steps, h, plant.n_states,
                         plant.n_inputs)


def _zoh(A: np.ndarray, B: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{Aτ}, ∫₀^τ e^{As} ds B) from one block matrix exponential."""
    Phi, Gamma, finite = zoh_many(A, B, np.asarray(tau))
    if not finite:
        raise _range_error(A, B, tau)
    return Phi, Gamma


def zoh_many(A: np.ndarray, B: np.ndarray, tau: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``_zoh`` of stacked (…, n, n) A and (…, n, nu) B at τ (…,) s, one exponential each.

    Returns e^{Aτ}, the input integral and a mask, False where the exponential left the
    floating-point range (or LAPACK failed): there ``_zoh`` raises NumericalRangeError.
    """
    n, nu = B.shape[-2:]
    block = np.zeros((*B.shape[:-2], n + nu, n + nu))
    scale = tau[..., None, None]
    block[..., :n, :n] = A * scale
    block[..., :n, n:] = B * scale
    with np.errstate(over="ignore", invalid="ignore"):
        try:
            E = expm(block)
        except np.linalg.LinAlgError:  # one failed slice must not fail its neighbours
            E = np.stack([_expm_or_nan(b) for b in block.reshape(-1, n + nu, n + nu)]
                         ).reshape(block.shape)
    finite = np.all(np.isfinite(E), axis=(-2, -1))
    return E[..., :n, :n], E[..., :n, n:], finite


def _expm_or_nan(block: np.ndarray) -> np.ndarray:
    """expm of one block, NaN where LAPACK fails on it."""
    try:
        return expm(block)
    except np.linalg.LinAlgError:
        return np.full_like(block, np.nan)


def _range_error(A: np.ndarray, B: np.ndarray, tau: float) -> NumericalRangeError:
    """The error of a plant whose e^(Aτ) leaves the floating-point range."""
    scale = max(np.max(np.abs(A * tau), initial=0.0), np.max(np.abs(B * tau), initial=0.0))
    return NumericalRangeError(
        f"the plant cannot be sampled at {tau:g} s: e^(A·{tau:g}) leaves the floating-point "
        f"range (largest entry of A·h is {scale:.3g}); rescale the model or its units",
        stage="discretize")
