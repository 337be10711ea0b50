"""Gains of the state-feedback family: placement, LQR, N̄, integral action, observers.

Conventions are python-control's (and MATLAB's): u = −K x, closed loop A − B K; an
observer x̂' = A x̂ + B u + L (y − C x̂), L = place(Aᵀ, Cᵀ, poles)ᵀ. ``design:
continuous`` computes on (A, B) and the sampled controller applies the same K;
``design: discrete`` computes on the ZOH model (Φ, Γ) at the sample time h, with poles
in the z-plane. Integral action augments the state with ξ = ∫(r − y): continuous
[[A, 0], [−C, 0]], [[B], [0]]; discrete (forward Euler, as run) [[Φ, 0], [−h C, I]], [[Γ], [0]].

Every observer runs as a discrete predictor at h,
x̂[k+1] = Φ x̂[k] + Γ u[k] + L_d (y[k] − C x̂[k]), so the estimation error obeys
e[k+1] = (Φ − L_d C) e[k] exactly. A continuous design (poles, speedup or a given L)
is mapped pole by pole, z = e^{s h}, and L_d placed on (Φᵀ, Cᵀ) for those poles;
the Kalman filter is the steady-state predictor gain of ``dlqe`` on (Φ, G = I, C).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ctrlrun.errors import (
    DesignError,
    RiccatiError,
    UncontrollableError,
    UnobservableError,
)
from ctrlrun.plants.discretize import discretize
from ctrlrun.plants.linear import LinearPlant, bare_plant
from ctrlrun.plants.memo import per_plant
from ctrlrun.plants.modes import uncontrollable_modes
from ctrlrun.records import roots_text
from ctrlrun.spec import controllers as spec

__all__ = [
    "ObserverDesign",
    "StateFeedbackDesign",
    "design_state_feedback",
    "weight_matrix",
]

_STAGE = "design"
_STABLE_MARGIN = 1e-9
_PIN_RTOL = 1e-6


@dataclass(frozen=True)
class ObserverDesign:
    """An observer's gain as designed and as applied at the sample time.

    ``L`` and ``poles`` are in the design's domain (continuous L and s-plane poles, or
    the discrete gain and z-plane poles); ``L_discrete`` and ``poles_discrete`` are
    what runs. ``claimed_poles`` / ``L_for_claimed`` are set when a given L came with
    the poles it is meant to give.
    """

    method: str
    L: np.ndarray
    poles: np.ndarray
    L_discrete: np.ndarray
    poles_discrete: np.ndarray
    claimed_poles: np.ndarray | None = None
    L_for_claimed: np.ndarray | None = None


@dataclass(frozen=True)
class StateFeedbackDesign:
    """K (m × n, or m × (n + p) = [Kx, Ki] with integral action), P, poles and N̄.

    ``closed_loop_poles`` are those of the design's ``domain``; ``sampled_poles`` the
    z-plane poles of the state-feedback loop as run every ``sample_time`` s, on the
    plant's zero-order-hold model (``Phi``, ``Gamma``) at that period. ``design_pair``
    is the (A, B) K was computed on, in the design's domain (augmented by ∫(r − y) with
    integral action): K(sI − A)⁻¹B on it is the textbook loop at the plant input.
    ``given_in_z``: the plant was discrete (``dt``), (Phi, Gamma) its own (A, B).
    """

    method: str
    domain: str
    tracking: str
    K: np.ndarray
    P: np.ndarray | None
    closed_loop_poles: np.ndarray
    sampled_poles: np.ndarray
    nbar: np.ndarray | None
    observer: ObserverDesign | None
    sample_time: float
    n_states: int
    Phi: np.ndarray
    Gamma: np.ndarray
    design_pair: tuple[np.ndarray, np.ndarray]
    given_in_z: bool = False

    @property
    def state_gain(self) -> np.ndarray:
        """The gain on the plant state."""
        return self.K[:, : self.n_states]

    @property
    def integral_gain(self) -> np.ndarray:
        """The gain on the integrated error (m × p; m × 0 without integral action)."""
        return self.K[:, self.n_states:]


def design_state_feedback(controller: spec.Lqr | spec.StateFeedback, plant: LinearPlant,
                          sample_time: float) -> StateFeedbackDesign:
    """Design the gains of ``controller`` for ``plant`` (deviations) sampled at h (s).

    Memoised on the plant's matrices, the controller spec's value and h: a repeat run
    does not solve the Riccati equation again (a design that raised is not kept).

    Raises
    ------
    UncontrollableError
        Placement on a pair with an uncontrollable mode, or LQR on a pair with an
        unstable one (PBH test); the message lists the modes.
    RiccatiError
        The Riccati equation has no stabilising solution (Q leaves a mode on the
        stability boundary undetectable, R not positive definite).
    UnobservableError
        An observer on a pair (A, C) with an unobservable (Kalman: undetectable) mode.
    DesignError
        N̄ does not exist (the loop has a zero at s = 0, z = 1) or placement is impossible.
    """
    key = _SpecValue(type(controller), controller.model_dump_json(), controller)
    return _design(plant, key, sample_time)


@dataclass(frozen=True)
class _SpecValue:
    """A controller spec hashable by value (its kind and JSON), for the memo of designs."""

    kind: type
    json: str
    value: spec.Lqr | spec.StateFeedback = field(compare=False)


@per_plant
def _design(plant: LinearPlant, key: _SpecValue, sample_time: float) -> StateFeedbackDesign:
    """:func:`design_state_feedback` of ``key.value`` (the memoised work)."""
    controller = key.value
    h = sample_time
    A, B, C = plant.A, plant.B, plant.C
    n = plant.n_states
    if plant.dt is None:
        sampled = discretize(bare_plant(A, B, C, plant.D), h)
        Phi, Gamma = sampled.Phi, sampled.Gamma0
    else:
        Phi, Gamma = A, B  # a discrete plant is its own model at h = dt (the spec sees to it)
    discrete = controller.design == "discrete"
    integral = controller.tracking == "integral"
    Ad, Bd = (Phi, Gamma) if discrete else (A, B)
    if integral:
        Ad, Bd = _augmented(Ad, Bd, C, h if discrete else None)
    method, K, P = _gain(controller, Ad, Bd, discrete)
    poles = np.linalg.eigvals(Ad - Bd @ K)
    As, Bs = _augmented(Phi, Gamma, C, h) if integral else (Phi, Gamma)
    sampled_poles = np.linalg.eigvals(As - Bs @ K)
    nbar = None
    if controller.tracking == "nbar":
        nbar = _nbar(Ad, Bd, C, K, discrete)
    observer = None
    if controller.observer is not None:
        observer = _observer(controller.observer, A, C, Phi, h, discrete, poles)
    if controller.gains is not None:
        _check_pinned(controller.gains, K, observer)
    return StateFeedbackDesign(method, controller.design, controller.tracking, K, P, poles,
                               sampled_poles, nbar, observer, h, n, Phi, Gamma, (Ad, Bd),
                               plant.dt is not None)


def weight_matrix(value: list) -> np.ndarray:
    """A weight as written: a list is the diagonal, a list of rows the matrix."""
    array = np.array(value, dtype=float)
    return array if array.ndim == 2 else np.diag(array)


def _check_pinned(gains: spec.Gains, K: np.ndarray, observer: ObserverDesign | None) -> None:
    """A recorded K (and L) must be what the design gives now."""
    pinned = [("K", np.array(gains.K, dtype=float), K)]
    if gains.L is not None:
        pinned.append(("L", np.array(gains.L, dtype=float), None if observer is None
                       else observer.L))
    for name, recorded, designed in pinned:
        if designed is None or recorded.shape != designed.shape or not np.allclose(
                recorded, designed, rtol=_PIN_RTOL, atol=_PIN_RTOL * np.abs(designed).max()):
            got = "no observer" if designed is None else str(np.round(designed, 9).tolist())
            raise DesignError(f"gains.{name} records {recorded.tolist()} but the design now "
                              f"gives {got}", stage=_STAGE)


def _augmented(A: np.ndarray, B: np.ndarray, C: np.ndarray, h: float | None
               ) -> tuple[np.ndarray, np.ndarray]:
    """The pair with ξ = ∫(r − y) appended: continuous (h None) or forward Euler at h."""
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    coupling, memory = (-C, np.zeros((p, p))) if h is None else (-h * C, np.eye(p))
    Aa = np.block([[A, np.zeros((n, p))], [coupling, memory]])
    Ba = np.vstack([B, np.zeros((p, m))])
    return Aa, Ba


def _gain(controller: spec.Lqr | spec.StateFeedback, A: np.ndarray, B: np.ndarray,
          discrete: bool) -> tuple[str, np.ndarray, np.ndarray | None]:
    """(method, K, P) of the controller's own rule on the pair (A, B)."""
    if isinstance(controller, spec.Lqr):
        return _lqr(controller, A, B, discrete)
    if controller.K is not None:
        return "given", np.array(controller.K, dtype=float), None
    _require_controllable(A, B, discrete, every_mode=True)
    method, K = _place(A, B, _roots(controller.poles))
    return method, K, None


def _lqr(controller: spec.Lqr, A: np.ndarray, B: np.ndarray, discrete: bool
         ) -> tuple[str, np.ndarray, np.ndarray]:
    """python-control's ``lqr`` (or ``dlqr``), its solution checked to be stabilising."""
    _require_controllable(A, B, discrete, every_mode=False)
    N = None if controller.N is None else np.array(controller.N, dtype=float)
    K, P = lqr_gain(A, B, weight_matrix(controller.Q), weight_matrix(controller.R), N=N,
                    discrete=discrete)
    return "dlqr" if discrete else "lqr", K, P


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, *,
             N: np.ndarray | None = None, discrete: bool) -> tuple[np.ndarray, np.ndarray]:
    """(K, P) of python-control's ``lqr`` (``dlqr``), checked to be stabilising.

    SciPy's Riccati solvers, whether or not slycot is installed (for H∞ synthesis): the
    same numbers everywhere, and their errors are the ones mapped below.

    Raises
    ------
    RiccatiError
        R is not positive definite, or the Riccati equation has no stabilising solution.
    """
    import control

    if np.any(np.linalg.eigvalsh(R) <= 0):
        raise RiccatiError(f"LQR needs R positive definite; R has eigenvalues "
                           f"{roots_text(np.linalg.eigvalsh(R))}", stage=_STAGE)
    solve = control.dlqr if discrete else control.lqr
    arguments = (A, B, Q, R) if N is None else (A, B, Q, R, N)
    name = "dlqr" if discrete else "lqr"
    try:
        K, P, poles = solve(*arguments, method="scipy")
    except (ValueError, np.linalg.LinAlgError) as error:
        raise RiccatiError(f"the {'discrete' if discrete else 'continuous'} Riccati equation "
                           f"of {name} has no stabilising solution: {error}",
                           stage=_STAGE) from error
    if not _stable(np.asarray(poles), discrete):
        raise RiccatiError(
            f"the {'discrete' if discrete else 'continuous'} Riccati equation of {name} has no "
            f"stabilising solution: its closed-loop poles {roots_text(poles)} are not all "
            f"{'inside the unit circle' if discrete else 'in the left half-plane'} (Q leaves "
            f"a mode on the stability boundary undetectable: (A, Q^½) must be detectable)",
            stage=_STAGE)
    return np.asarray(K, dtype=float), np.asarray(P, dtype=float)


def _place(A: np.ndarray, B: np.ndarray, poles: np.ndarray) -> tuple[str, np.ndarray]:
    """Robust placement (``place``), Ackermann for one input with repeated poles."""
    import control

    repeated = len(_distinct(poles)) < len(poles)
    if B.shape[1] == 1 and repeated:
        return "acker", np.asarray(control.acker(A, B, poles), dtype=float).reshape(1, -1)
    try:
        return "place", np.asarray(control.place(A, B, poles), dtype=float)
    except ValueError as error:
        raise DesignError(f"pole placement failed for poles {roots_text(poles)}: {error}",
                          stage=_STAGE) from error


def _require_controllable(A: np.ndarray, B: np.ndarray, discrete: bool, every_mode: bool
                          ) -> None:
    """Refuse a pair with an uncontrollable mode (an unstable one when ``every_mode`` is off)."""
    modes = _failing_modes(A, B, discrete, every_mode)
    if modes.size:
        need = "placement needs every mode" if every_mode else "LQR needs every unstable mode"
        raise UncontrollableError(
            f"the pair (A, B) is not {'controllable' if every_mode else 'stabilisable'}: "
            f"{need} controllable, and the mode(s) {roots_text(modes)} are not (PBH test: "
            f"rank [λI − A, B] < {A.shape[0]})", stage=_STAGE)


def _failing_modes(A: np.ndarray, B: np.ndarray, discrete: bool, every_mode: bool
                   ) -> np.ndarray:
    """The distinct uncontrollable modes of (A, B); only the unstable ones unless every_mode."""
    modes = np.array(_distinct(uncontrollable_modes(A, B)), dtype=complex)
    return modes if every_mode else modes[~_stable_each(modes, discrete)]


def _nbar(A: np.ndarray, B: np.ndarray, C: np.ndarray, K: np.ndarray, discrete: bool
          ) -> np.ndarray:
    """N̄ = G(0)⁻¹ (G(1)⁻¹ discrete), G the DC gain from r to y of the state-feedback loop.

    Continuous: G(0) = −C (A − B K)⁻¹ B; discrete: G(1) = C (I − Φ + Γ K)⁻¹ Γ.
    """
    closed = A - B @ K
    if discrete:
        closed = np.eye(A.shape[0]) - closed
    try:
        dc_gain = C @ np.linalg.solve(closed, B) * (1.0 if discrete else -1.0)
        return np.linalg.inv(dc_gain)
    except np.linalg.LinAlgError as error:
        raise DesignError("tracking: nbar has no N̄: the closed loop's DC gain is singular (a "
                          "zero at s = 0, or a pole there); use tracking: integral",
                          stage=_STAGE) from error


def _observer(observer: spec.Luenberger | spec.Kalman, A: np.ndarray, C: np.ndarray,
              Phi: np.ndarray, h: float, discrete: bool, controller_poles: np.ndarray
              ) -> ObserverDesign:
    """Design the observer; every kind also gives the discrete predictor gain that runs."""
    if isinstance(observer, spec.Kalman):
        return _kalman(observer, Phi, C)
    _require_observable(A, C, discrete=False, every_mode=True)
    pair = (Phi, C) if discrete else (A, C)
    claimed = L_for_claimed = None
    if observer.L is not None:
        L = np.array(observer.L, dtype=float)
        method = "given"
        if observer.poles is not None:
            claimed = _roots(observer.poles)
            L_for_claimed = _observer_gain(*pair, claimed)[1]
    else:
        if observer.speedup is not None:
            wanted = observer.speedup * _continuous(controller_poles, h, discrete)
            if discrete:
                wanted = np.exp(wanted * h)
        else:
            wanted = _roots(observer.poles)
        method, L = _observer_gain(*pair, wanted)
    poles = np.linalg.eigvals(pair[0] - L @ C)
    if discrete:
        L_discrete, poles_discrete = L, poles
    else:
        poles_discrete = np.exp(poles * h)
        L_discrete = _observer_gain(Phi, C, poles_discrete)[1]
    return ObserverDesign(method, L, poles, L_discrete, poles_discrete, claimed, L_for_claimed)


def _observer_gain(A: np.ndarray, C: np.ndarray, poles: np.ndarray) -> tuple[str, np.ndarray]:
    """(method, L) with eig(A − L C) = poles, by duality: L = place(Aᵀ, Cᵀ, poles)ᵀ."""
    method, gain = _place(A.T, C.T, poles)
    return method, gain.T


def _kalman(observer: spec.Kalman, Phi: np.ndarray, C: np.ndarray) -> ObserverDesign:
    """Steady-state predictor gain of ``dlqe`` on (Φ, I, C, Qn, Rn)."""
    import control

    _require_observable(Phi, C, discrete=True, every_mode=False)
    Qn, Rn = weight_matrix(observer.Qn), weight_matrix(observer.Rn)
    try:
        L, _, poles = control.dlqe(Phi, np.eye(Phi.shape[0]), C, Qn, Rn, method="scipy")
    except (ValueError, np.linalg.LinAlgError) as error:
        raise RiccatiError(f"the Kalman filter's Riccati equation has no stabilising "
                           f"solution: {error}", stage=_STAGE) from error
    L = np.asarray(L, dtype=float)
    poles = np.linalg.eigvals(Phi - L @ C)
    if not _stable(poles, discrete=True):
        raise RiccatiError(f"the Kalman filter's Riccati equation has no stabilising "
                           f"solution: its poles {roots_text(poles)} are not all inside the unit "
                           f"circle (Qn leaves a mode on the unit circle unexcited)", stage=_STAGE)
    return ObserverDesign("kalman", L, poles, L, poles)


def _require_observable(A: np.ndarray, C: np.ndarray, discrete: bool, every_mode: bool
                        ) -> None:
    """Refuse a pair (A, C) with an unobservable (undetectable) mode, by duality."""
    modes = _failing_modes(A.T, C.T, discrete, every_mode)
    if modes.size:
        what = "observable" if every_mode else "detectable"
        raise UnobservableError(
            f"the pair (A, C) is not {what}: an observer needs every "
            f"{'' if every_mode else 'unstable '}mode seen in y, and the mode(s) "
            f"{roots_text(modes)} are not (PBH test: rank [λI − A; C] < {A.shape[0]})",
            stage=_STAGE)


def _continuous(poles: np.ndarray, h: float, discrete: bool) -> np.ndarray:
    """s-plane poles: as they are, or ln(z)/h for z-plane ones."""
    return np.log(poles.astype(complex)) / h if discrete else poles


def _roots(values: list[float | list[float]] | None) -> np.ndarray:
    """Poles as written ([re, im] pairs) as a complex array; real when all are real."""
    roots = np.array([complex(*v) if isinstance(v, list) else complex(v) for v in values or []])
    return roots.real if not np.any(roots.imag) else roots


def _distinct(values: np.ndarray, tol: float = 1e-9) -> list[complex]:
    kept: list[complex] = []
    for value in np.asarray(values, dtype=complex):
        if all(abs(value - other) > tol * max(1.0, abs(value)) for other in kept):
            kept.append(complex(value))
    return kept


def _stable_each(values: np.ndarray, discrete: bool) -> np.ndarray:
    values = np.asarray(values, dtype=complex)
    if discrete:
        return np.abs(values) < 1 - _STABLE_MARGIN
    return values.real < -_STABLE_MARGIN


def _stable(values: np.ndarray, discrete: bool) -> bool:
    return bool(np.all(_stable_each(values, discrete)))
