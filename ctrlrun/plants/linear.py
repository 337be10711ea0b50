"""Linear plants, continuous or discrete: one state-space record for every linear kind."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ctrlrun.spec import plants as spec

__all__ = ["LinearPlant", "OperatingPoint", "bare_plant", "companion", "companion_arrays",
           "feedthrough_numerator", "from_transfer_function", "linear_plant"]


@dataclass(frozen=True)
class OperatingPoint:
    """Where a linear model was taken: state ``x``, input ``u`` and output ``y`` there.

    A plant carrying one is in deviations: its x, u, y are x − x_eq, u − u_eq, y − y_eq.
    """

    x: np.ndarray
    u: np.ndarray
    y: np.ndarray


@dataclass(frozen=True)
class LinearPlant:
    """dx/dt = A x + B u(t − delay) + offset, y = C x + D u(t − delay).

    ``offset`` is a constant drift (the oven's ambient loss); ``delay`` is in s.
    ``operating_point`` is set on a linearisation: the model is then in deviations.
    ``dt`` (s) set makes the plant discrete: x[k+1] = A x[k] + B u[k − delay/dt],
    y[k] = C x[k] + D u[k − delay/dt] (the delay a whole number of samples).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x0: np.ndarray
    delay: float = 0.0
    offset: np.ndarray | None = None
    state_names: tuple[str, ...] = ()
    description: tuple[tuple[str, str], ...] = field(default_factory=tuple)
    operating_point: OperatingPoint | None = None
    dt: float | None = None

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) of the SISO plant, delay excluded, highest power first; in s, or in
        z for a discrete plant (``dt`` set)."""
        if self.n_states == 0:
            return self.D[0].copy(), np.ones(1)
        # C (sI - A)^{-1} B + D = (det(sI - A + BC) + (D - 1) det(sI - A)) / det(sI - A).
        den = np.poly(self.A)
        return _trim(feedthrough_numerator(np.poly(self.A - self.B @ self.C), den,
                                           self.D[0, 0])), den


def feedthrough_numerator(closed: np.ndarray, den: np.ndarray, d: ArrayLike) -> np.ndarray:
    """num of C (sI − A)^{−1} B + D from closed = det(sI − A + BC), den = det(sI − A)
    and D (highest power first; rows of stacks alike, ``d`` one per row), leading zeros
    kept: coefficients at or below 1e-12 of the largest are rounding and set to 0."""
    num = closed + (d - 1.0) * den
    scale = np.max(np.abs(num), axis=-1, keepdims=True, initial=0.0)
    return np.where(np.abs(num) <= 1e-12 * scale, 0.0, num)


def bare_plant(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | None = None
               ) -> LinearPlant:
    """The model (A, B, C, D) alone: at rest, no dead time, no drift (D zero if not given).

    For the numerics of a derived model (a loop, a law, a design pair): its transfer
    function, or its zero-order-hold samples through ``discretize``.
    """
    if D is None:
        D = np.zeros((C.shape[0], B.shape[1]))
    return LinearPlant(A, B, C, D, np.zeros(A.shape[0]))


def linear_plant(plant: spec.TransferFunctionPlant | spec.StateSpacePlant | spec.ZpkPlant
                 ) -> LinearPlant:
    """Build the numeric plant of a tf, ss or zpk spec."""
    if isinstance(plant, spec.TransferFunctionPlant):
        return from_transfer_function(plant.num, plant.den, plant.delay, _rows(plant), plant.dt)
    if isinstance(plant, spec.ZpkPlant):
        num = plant.gain * np.atleast_1d(np.poly(plant.roots("zeros")))
        den = np.atleast_1d(np.poly(plant.roots("poles")))
        return from_transfer_function(np.real(num), np.real(den), plant.delay, _rows(plant),
                                      plant.dt)
    A = np.array(plant.A, dtype=float)
    B = np.array(plant.B, dtype=float)
    C = np.array(plant.C, dtype=float)
    D = np.array(plant.D, dtype=float) if plant.D is not None else np.zeros((len(C), B.shape[1]))
    n = A.shape[0]
    x0 = np.array(plant.x0, dtype=float) if plant.x0 is not None else np.zeros(n)
    names = tuple(plant.state_names or (f"x{i + 1}" for i in range(n)))
    return LinearPlant(A, B, C, D, x0, plant.delay, None, names, _rows(plant), dt=plant.dt)


def from_transfer_function(num: ArrayLike, den: ArrayLike, delay: float = 0.0,
                           description: tuple[tuple[str, str], ...] = (),
                           dt: float | None = None) -> LinearPlant:
    """Controllable-canonical realisation of num/den (highest power first; in z with
    sample time ``dt`` s)."""
    A, B, C, D = companion(num, den)
    n = A.shape[0]
    names = tuple(f"x{i + 1}" for i in range(n))
    return LinearPlant(A, B, C, D, np.zeros(n), delay, None, names, description, dt=dt)


def companion(num: ArrayLike, den: ArrayLike
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controllable canonical (A, B, C, D) of a proper num/den, highest power first."""
    num, den = _trim(np.atleast_1d(np.asarray(num, float))), _trim(np.asarray(den, float))
    return companion_arrays(num, den)


def companion_arrays(num: np.ndarray, den: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``companion`` of num and den without leading zeros, or of stacks of them (leading
    axes: one plant each, all of one degree), so that a batch gets the same values."""
    batch = den.shape[:-1]
    num, den = num / den[..., :1], den / den[..., :1]
    n = den.shape[-1] - 1
    num = np.concatenate([np.zeros((*batch, n + 1 - num.shape[-1])), num], axis=-1)
    D = num[..., None, :1]
    A = np.zeros((*batch, n, n))
    if n:
        A[..., 0, :] = -den[..., 1:]
        A[..., 1:, :-1] = np.eye(n - 1)
    B = np.zeros((*batch, n, 1))
    B[..., :1, :] = 1.0
    C = (num[..., 1:] - num[..., :1] * den[..., 1:])[..., None, :]
    return A, B, C, D


def _trim(coefficients: np.ndarray) -> np.ndarray:
    nonzero = np.flatnonzero(coefficients)
    return coefficients[nonzero[0]:] if nonzero.size else coefficients[-1:]


def _rows(plant: spec.TransferFunctionPlant | spec.StateSpacePlant | spec.ZpkPlant
          ) -> tuple[tuple[str, str], ...]:
    """The report's plant rows of a tf, ss or zpk spec (its kind is shown apart)."""
    data = plant.model_dump(exclude_none=True, exclude={"kind"})
    return tuple((key, str(value)) for key, value in data.items())
