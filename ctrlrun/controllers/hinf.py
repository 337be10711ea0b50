"""Mixed-sensitivity H∞ controller (``hinf``): synthesised in s, run sampled.

Design: python-control's ``mixsyn`` (slycot's SB10AD, optimal γ) minimises
‖[W1·S; W2·K·S; W3·T]‖∞ over stabilising K for the continuous SISO plant G without its
dead time, S = 1/(1 + GK), T = GK/(1 + GK). SB10AD needs no poles of G on the
imaginary axis: each is moved ``pole_shift`` rad/s into the left half-plane first
(MATLAB's documented workaround for mixsyn; the report states each shift). Near the
optimal γ the controller has modes far beyond any bandwidth (|s| ~ 1e8): those faster
than 10·π/h are residualised (singular perturbation, DC gain kept; the change of
K(jω) up to π/h is recorded). K is then discretised by Tustin's bilinear map
s = (2/h)(z − 1)/(z + 1) (stable K stays stable, frequencies warp near π/h) and run as

    e = r − y,  [z⁺; v] = [[Ad, Bd], [Cd, Dd]]·[z; e],  u = sat(v)

(no anti-windup: with output limits the loop is the linear one only while unsaturated).
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import math
import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import linalg

from ctrlrun.errors import DesignError, HinfSynthesisError
from ctrlrun.plants.linear import LinearPlant, bare_plant
from ctrlrun.sim.ops import Ops
from ctrlrun.spec.hinf import Hinf, Weight

__all__ = ["HinfController", "HinfSynthesis", "hinf_controller", "synthesize"]

# Modes of K faster than this multiple of the Nyquist frequency π/h are residualised.
_FAST_MODE_FACTOR = 10.0
# A plant pole with |Re p| below this times max(1, |p|) is on the imaginary axis.
_AXIS_RTOL = 1e-9
_CONTINUOUS_DESCRIPTION = (
    "continuous loop L(s) = K(s)·G(s)·e^(−s·delay), the textbook value: K(s) the H∞ "
    "controller from mixsyn (fast modes residualised), sampling and hold not modelled"
)


@dataclass(frozen=True)
class HinfSynthesis:
    """What the synthesis made: γ, the continuous K (as run, before Tustin), the pole
    shifts ((pole, shifted pole) pairs, rad/s), the residualised modes (rad/s) and the
    largest relative change of |K(jω)| they cause up to π/h."""

    gamma: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    shifts: tuple[tuple[complex, complex], ...]
    residualised: tuple[complex, ...]
    residual_change: float
    synthesis_order: int
    delay: float


@dataclass(frozen=True, eq=False)
class HinfController:
    """The discrete law u = sat(K(z)(r − y)); ``law`` = [[Ad, Bd], [Cd, Dd]]."""

    sample_time: float
    law: np.ndarray
    synthesis: HinfSynthesis
    spec: Hinf
    output_min: float = -math.inf
    output_max: float = math.inf

    internal_names: tuple[str, ...] = ()
    traceable = True
    measures_state = False
    parameters: tuple[str, ...] = ()
    continuous_description = _CONTINUOUS_DESCRIPTION

    @property
    def n_states(self) -> int:
        return self.law.shape[0] - 1

    def initial_state(self, r_before: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """K at rest."""
        return np.zeros(self.n_states)

    def step(self, z: Any, r: Any, y: Any, ops: Ops) -> tuple[Any, Any, Any]:
        """One sample: (next state, u, no internals)."""
        out = ops.mv(self.law, ops.vertcat(z, r[0] - y[0]))
        n = self.n_states
        u = out[n:]
        if math.isfinite(self.output_min) or math.isfinite(self.output_max):
            u = ops.fmin(ops.fmax(u, self.output_min), self.output_max)
        return out[:n], u, ops.vertcat()

    def feedback_state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of the law from y to u with r = 0 (e = −y), saturation ignored."""
        n = self.n_states
        law = self.law
        return law[:n, :n], -law[:n, n:], law[n:, :n], -law[n:, n:]

    def rows(self) -> list[tuple[str, str]]:
        """The report's controller rows: weights, synthesis and discretisation."""
        weights = self.spec.weights
        rows = [(name, _text(weight)) for name, weight in
                (("W1", weights.W1), ("W2", weights.W2), ("W3", weights.W3)) if weight]
        rows += [("synthesis", "mixsyn (python-control; slycot SB10AD), optimal γ"),
                 ("pole_shift", f"{self.spec.pole_shift:g} rad/s (plant poles on the "
                                "imaginary axis only)"),
                 ("discretisation", f"Tustin (bilinear) of K(s) at h = {self.sample_time:g} s"),
                 ("output limits", f"[{self.output_min:g}, {self.output_max:g}], no "
                                   "anti-windup")]
        return rows

    def record(self) -> dict[str, Any]:
        """``analysis.hinf``: γ, the controller's order, the shifts and the reduction."""
        s = self.synthesis
        notes = [f"plant pole {_complex(p)} on the imaginary axis moved {self.spec.pole_shift:g} "
                 f"rad/s to {_complex(q)} for the synthesis only (SB10AD admits none on the "
                 "axis); the loop simulated and analysed has the true plant"
                 for p, q in s.shifts]
        if s.residualised:
            notes.append(f"{len(s.residualised)} mode(s) of K faster than "
                         f"{_FAST_MODE_FACTOR:g}·π/h (fastest |s| = "
                         f"{max(abs(p) for p in s.residualised):.3g} rad/s) residualised, DC "
                         f"gain kept: |K(jω)| changes by at most {s.residual_change:.2g} "
                         "(relative) up to π/h")
        if s.delay:
            notes.append(f"the plant's dead time ({s.delay:g} s) is not in the synthesis; "
                         "the loop as run and its margins include it")
        return {"gamma": s.gamma, "synthesis_order": s.synthesis_order,
                "controller_order": self.n_states,
                "controller_poles_rad_s": [[p.real, p.imag] for p in np.linalg.eigvals(s.A)],
                "discretisation": "tustin", "notes": notes}

    def continuous_transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) of K(s) before Tustin, u = −K(s)·y: the continuous loop's C(s)."""
        s = self.synthesis
        return bare_plant(s.A, s.B, s.C, s.D).transfer_function()


def hinf_controller(spec: Hinf, plant: LinearPlant, sample_time: float) -> HinfController:
    """Synthesise K for ``plant`` (continuous, SISO) and discretise it at ``sample_time``."""
    from scipy import signal  # scipy.signal is slow to import: only where it is used

    synthesis = synthesize(spec, plant, math.pi / sample_time)
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((synthesis.A, synthesis.B, synthesis.C,
                                              synthesis.D), sample_time, method="bilinear")
    low, high = spec.output_limits or (-math.inf, math.inf)
    return HinfController(sample_time, np.block([[Ad, Bd], [Cd, Dd]]), synthesis, spec, low,
                          high)


def synthesize(spec: Hinf, plant: LinearPlant, nyquist: float) -> HinfSynthesis:
    """mixsyn on the shifted plant, modes of K beyond 10·``nyquist`` rad/s residualised.

    Raises
    ------
    DesignError
        For a plant that is not continuous and SISO.
    HinfSynthesisError
        When slycot is missing or SB10AD finds no controller with finite γ.
    """
    import control

    if plant.n_inputs != 1 or plant.n_outputs != 1 or plant.dt is not None:
        raise DesignError("hinf: expected a continuous SISO plant (one input, one output, "
                          "no dt)", stage="design")
    num, den = plant.transfer_function()
    g = control.minreal(control.tf(num, den), verbose=False)
    poles = np.roots(g.den[0][0])
    on_axis = np.abs(poles.real) <= _AXIS_RTOL * np.maximum(1.0, np.abs(poles))
    shifted = np.where(on_axis, poles - spec.pole_shift, poles)
    g = control.tf(g.num[0][0], g.den[0][0][0] * np.real(np.poly(shifted)))
    w = spec.weights
    _check_control_weighted(g, w)
    try:
        with warnings.catch_warnings(), _single_threaded_slycot():
            warnings.simplefilter("ignore", FutureWarning)  # python-control's own connect()
            k, _, (gamma, _) = control.mixsyn(g, _tf(w.W1), _tf(w.W2), _tf(w.W3))
    except ImportError as error:
        raise HinfSynthesisError(f"hinf: H∞ synthesis needs slycot (pip install slycot): "
                                 f"{error}", stage="design") from error
    except (RuntimeError, ArithmeticError, ValueError, np.linalg.LinAlgError) as error:
        raise HinfSynthesisError(_failure(error), stage="design") from error
    if not math.isfinite(gamma):
        raise HinfSynthesisError(_failure(None), stage="design")
    A, B, C, D = (np.asarray(m, dtype=float) for m in (k.A, k.B, k.C, k.D))
    order = A.shape[0]
    A, B, C, D, fast = _residualise(A, B, C, D, _FAST_MODE_FACTOR * nyquist)
    change = _relative_change(k, (A, B, C, D), nyquist) if fast.size else 0.0
    pairs = tuple((complex(p), complex(q)) for p, q, moved in zip(poles, shifted, on_axis,
                                                                   strict=True) if moved)
    return HinfSynthesis(float(gamma), A, B, C, D, pairs, tuple(complex(p) for p in fast),
                         change, order, plant.delay)


def _check_control_weighted(g: Any, weights: Any) -> None:
    """SB10AD needs D12 of full column rank: the control input must reach the errors
    directly (W2(∞) ≠ 0, or W3·G biproper). Without it SB10AD never returns."""
    import control

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # python-control's own connect()
        augmented = control.augw(g, _tf(weights.W1), _tf(weights.W2), _tf(weights.W3))
    d12 = np.asarray(augmented.D)[:-1, 1:]
    if not np.any(d12):
        raise HinfSynthesisError(_failure(None, "D12 = 0: nothing weights u directly"),
                                 stage="design")


@contextlib.contextmanager
def _single_threaded_slycot() -> Iterator[None]:
    """Slycot's bundled OpenBLAS at one thread while SB10AD runs, then as it was.

    SB10AD's γ-iteration makes thousands of tiny BLAS calls; with two BLAS threads on a
    loaded machine they took 15.6 s against 0.18 s on one (measured here, 5 states).
    Where the library is not found (another slycot build) nothing changes.
    """
    try:
        import slycot

        folder = os.path.join(os.path.dirname(slycot.__file__), os.pardir, "slycot.libs")
        library = ctypes.CDLL(glob.glob(os.path.join(folder, "libscipy_openblas*.so"))[0])
        threads = library.scipy_openblas_get_num_threads()
        library.scipy_openblas_set_num_threads(1)
    except (ImportError, IndexError, OSError, AttributeError):
        yield
        return
    try:
        yield
    finally:
        library.scipy_openblas_set_num_threads(threads)


def _tf(weight: Weight | None) -> Any:
    """A weight as a python-control transfer function (None stays None)."""
    import control

    return None if weight is None else control.tf(weight.num, weight.den)


def _text(weight: Weight) -> str:
    """A weight as 'num / den' in s."""
    return (f"({_polynomial(weight.num)}) / ({_polynomial(weight.den)})")


def _polynomial(coefficients: list[float]) -> str:
    degree = len(coefficients) - 1
    terms = [f"{c:g}" + ("" if k == degree else "·s" if k == degree - 1 else f"·s^{degree - k}")
             for k, c in enumerate(coefficients) if c]
    return " + ".join(terms).replace("+ -", "− ") or "0"


def _complex(value: complex) -> str:
    if value.imag == 0:
        return f"{value.real:g}"
    return f"{value.real:g} {'+' if value.imag > 0 else '−'} {abs(value.imag):g}j"


def _failure(error: Exception | None, why: str = "γ is infinite") -> str:
    """The message of a synthesis that found no controller."""
    reason = f": {error}" if error is not None else f": {why}"
    return ("hinf: mixed-sensitivity synthesis (mixsyn/SB10AD) found no stabilising "
            f"controller{reason}. Check that W1, W2, W3 are stable (a weight pole on the "
            "imaginary axis, like 1/s, must become 1/(s + ε)) and that W2 is given, or W3 "
            "makes W3·G biproper (the problem needs a full-rank D12)")


def _residualise(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, limit: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C, D) without the modes |λ| > ``limit`` (singular perturbation), and those λ.

    Real Schur form ordered slow first, A = [[A11, A12], [0, A22]], decoupled by the
    Sylvester solution X of A11·X − X·A22 = −A12; the fast part's ẋ2 = 0 leaves
    D − C2·A22⁻¹·B2 (the DC gain is exact).
    """
    eigenvalues = np.linalg.eigvals(A)
    fast = eigenvalues[np.abs(eigenvalues) > limit]
    if fast.size == 0:
        return A, B, C, D, fast
    T, Z, slow = linalg.schur(A, output="real", sort=lambda re, im: math.hypot(re, im) <= limit)
    B, C = Z.T @ B, C @ Z
    A11, A12, A22 = T[:slow, :slow], T[:slow, slow:], T[slow:, slow:]
    X = linalg.solve_sylvester(A11, -A22, -A12)
    B1, B2 = B[:slow] - X @ B[slow:], B[slow:]
    C1, C2 = C[:, :slow], C[:, slow:] + C[:, :slow] @ X
    D = D - C2 @ np.linalg.solve(A22, B2)
    return A11, B1, C1, D, fast


def _relative_change(full: Any, reduced: tuple[np.ndarray, ...], nyquist: float) -> float:
    """max over ω ≤ π/h of |K_reduced(jω) − K(jω)|/|K(jω)|."""
    omega = np.geomspace(nyquist * 1e-6, nyquist, 400)
    before = _response(*(np.asarray(m, dtype=float) for m in (full.A, full.B, full.C, full.D)),
                       omega)
    after = _response(*reduced, omega)
    return float(np.max(np.abs(after - before) / np.abs(before)))


def _response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, omega: np.ndarray
              ) -> np.ndarray:
    """K(jω) = C(jωI − A)⁻¹B + D of a SISO realisation."""
    eye = np.eye(A.shape[0])
    return np.array([(C @ np.linalg.solve(1j * w * eye - A, B) + D)[0, 0] for w in omega])
