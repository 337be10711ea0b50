"""Everything ``ctrlrun analyze`` reports about one loop, computed, not drawn.

Poles and zeros (MATLAB ``damp`` style), DC gain and type, closed-loop stability from
the characteristic polynomial (Routh array and roots; Padé for dead time), every margin,
and the data the report's figures plot: the frequency response, the root locus and
the closed-loop step.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ctrlrun.analysis.delay_line import DENSE_ORDER
from ctrlrun.analysis.disk_margins import DiskMargins, disk_margins
from ctrlrun.analysis.frequency import (
    Margins,
    default_frequency_grid,
    frequency_response,
    margins,
    shifted_characteristic,
)
from ctrlrun.analysis.loop import PADE_ORDER, LoopModel, Mode, damp, system_type
from ctrlrun.analysis.routh import ParameterRange, RouthResult, routh_array, stable_parameter_range
from ctrlrun.errors import NumericalRangeError
from ctrlrun.plants.discretize import discretize
from ctrlrun.plants.linear import bare_plant, companion
from ctrlrun.records import root_pairs

__all__ = ["LoopAnalysis", "analyze_loop", "loop_gain_range", "loop_json", "range_json",
           "routh_json"]

_LOCUS_POINTS = 400
_STEP_SAMPLES = 5000
# The closed-loop step stops (NaN after) once |y| passes this: the loop is unstable.
_STEP_LIMIT = 1e12
_LARGEST_FLOAT = Fraction(np.finfo(float).max)
# Highest characteristic degree given an exact Routh array (about 1 s at 24).
_EXACT_ROUTH_DEGREE = 24
# Highest loop degree whose gain range is found symbolically (exact Routh in k).
_GAIN_RANGE_DEGREE = 10


@dataclass(frozen=True)
class LoopAnalysis:
    """The analysis of L = C·G; frequencies in rad/s, times in s."""

    model: LoopModel
    plant_poles: np.ndarray
    plant_zeros: np.ndarray
    closed_loop_poles: np.ndarray
    closed_loop_modes: tuple[Mode, ...]
    plant_dc_gain: float | None
    loop_type: int
    stable: bool
    routh: RouthResult | None
    margins: Margins
    disk: DiskMargins
    pade_order: int | None
    notes: tuple[str, ...]

    # What only figures and the gain-range table use is computed on first use.
    @functools.cached_property
    def omega(self) -> np.ndarray:
        """Frequency grid of the figures, rad/s."""
        return default_frequency_grid(self.model.loop)

    @functools.cached_property
    def loop_response(self) -> np.ndarray:
        """L on ``omega``."""
        return frequency_response(self.model.loop, self.omega)

    @functools.cached_property
    def nyquist_path(self) -> np.ndarray:
        """L along the indented Nyquist contour."""
        return _nyquist_path(self.model, self.omega)

    @functools.cached_property
    def locus(self) -> tuple[np.ndarray, np.ndarray]:
        """(gains k, closed-loop roots with one branch per column) of the root locus."""
        if _long_delay(self.model):
            return np.zeros(0), np.zeros((0, 0))
        return _root_locus(self.model)

    @functools.cached_property
    def step(self) -> tuple[np.ndarray, np.ndarray]:
        """(t in s, y): the closed-loop step of L/(1 + L)."""
        return _closed_loop_step(self.model, self.closed_loop_poles)

    @functools.cached_property
    def gain_range(self) -> ParameterRange | None:
        """Stable loop-gain multipliers (Routh in k), where exact and quick."""
        return loop_gain_range(self.model) if _exact_gain_range(self.model) else None


def analyze_loop(model: LoopModel) -> LoopAnalysis:
    """Analyse the loop of ``model`` (continuous or discrete, exact dead time).

    Raises
    ------
    IllPosedLoopError
        When 1 + L(∞) = 0: no closed loop to analyse.
    """
    model.check_well_posed()
    loop = model.loop
    notes: list[str] = []
    pade_order = PADE_ORDER if model.delay > 0 and model.dt is None else None
    if pade_order:
        notes.append(f"dead time {model.delay:g} s: exact in frequency response; closed-loop "
                     f"poles, Routh, root locus and step use a [{pade_order}/{pade_order}] Padé "
                     "approximant")
    loop_margins = margins(loop)
    long_delay = _long_delay(model)
    if long_delay:
        poles = np.zeros(0, complex)
        stable = bool(loop_margins.closed_loop_stable)
        routh = None
        notes.append(f"discrete loop with a dead time of {long_delay} samples: the closed-loop "
                     "poles, the Routh array (of the bilinear image) and the root locus are not "
                     "computed (cost O(N³)); stability comes from the argument principle")
    else:
        characteristic = model.characteristic_polynomial()
        poles = np.roots(characteristic)
        if model.dt is None:
            image = characteristic
            stable = bool(np.all(poles.real < 0))
        else:
            notes.append("discrete loop: Routh applied to the bilinear image z = (1 + w)/(1 − w) "
                         "of the characteristic polynomial (|z| < 1 ⟺ Re w < 0)")
            if loop.shifted is not None:  # the same polynomials in z − 1, well conditioned
                shifted = shifted_characteristic(loop, round(model.delay / model.dt))
                poles = 1.0 + np.roots(shifted)
                image = _bilinear(shifted, shifted=True)
            else:
                image = _bilinear(characteristic)
            stable = bool(np.all(np.abs(poles) < 1))
        routh = _routh(image, notes)
        if routh is not None and stable != routh.stable:
            notes.append("Routh and numerical roots disagree (roots near the imaginary axis); "
                         "the Routh verdict is exact for the coefficients as rounded")
    notes.extend(loop_margins.notes)
    plant_num, plant_den = model.plant
    return LoopAnalysis(
        model=model,
        plant_poles=np.roots(plant_den),
        plant_zeros=np.roots(plant_num) if len(plant_num) > 1 else np.zeros(0),
        closed_loop_poles=poles,
        closed_loop_modes=damp(poles, model.dt),
        plant_dc_gain=_dc_gain(plant_num, plant_den, model.dt),
        # Integrators are exact zeros at x = z − 1 = 0 where the shifted form exists.
        loop_type=system_type(loop.den, model.dt) if loop.shifted is None
        else system_type(loop.shifted[1]),
        stable=stable,
        routh=routh,
        margins=loop_margins,
        disk=disk_margins(loop),
        pade_order=pade_order,
        notes=tuple(notes),
    )


def _routh(coefficients: np.ndarray, notes: list[str]) -> RouthResult | None:
    """The exact Routh array, up to ``_EXACT_ROUTH_DEGREE`` (its fractions grow fast)."""
    degree = len(coefficients) - 1
    if degree > _EXACT_ROUTH_DEGREE:
        notes.append(f"characteristic polynomial of degree {degree}: the exact Routh array is "
                     f"computed up to degree {_EXACT_ROUTH_DEGREE} only (its fractions grow "
                     "exponentially); stability comes from the roots")
        return None
    return routh_array([float(c) for c in coefficients])


def loop_json(analysis: LoopAnalysis, *, gain_range: bool = True) -> dict[str, Any]:
    """The JSON document of ``ctrlrun analyze --json`` (names of the public contract).

    ``gain_range=False`` leaves out the loop-gain range (Routh in k), the costliest part.
    """
    m = analysis.margins
    return {
        "poles": root_pairs(analysis.plant_poles),
        "zeros": root_pairs(analysis.plant_zeros),
        "closed_loop_poles": root_pairs(analysis.closed_loop_poles),
        "damping": [
            {"pole": [mode.pole.real, mode.pole.imag], "natural_frequency_rad_s":
             mode.natural_frequency, "damping_ratio": mode.damping_ratio,
             "time_constant_s": mode.time_constant}
            for mode in analysis.closed_loop_modes
        ],
        "dc_gain": analysis.plant_dc_gain,
        "type": analysis.loop_type,
        "stable": analysis.stable,
        "routh": None if analysis.routh is None else routh_json(analysis.routh),
        "margins": {
            "gain_margin": m.gain_margin,
            "gain_margin_db": m.gain_margin_db,
            "phase_crossover_rad_s": m.phase_crossover_rad_s,
            "phase_margin_deg": m.phase_margin_deg,
            "gain_crossover_rad_s": m.gain_crossover_rad_s,
            "delay_margin_s": m.delay_margin_s,
            "sensitivity_peak": m.sensitivity_peak,
            "sensitivity_peak_rad_s": m.sensitivity_peak_rad_s,
            "complementary_peak": m.complementary_peak,
            "bandwidth_rad_s": m.bandwidth_rad_s,
            "disk_margin": analysis.disk.disk_margin,
            "disk_gain_margin_db": analysis.disk.disk_gain_margin_db,
            "disk_phase_margin_deg": analysis.disk.disk_phase_margin_deg,
            "disk_margin_rad_s": analysis.disk.disk_margin_rad_s,
            "all": [{"kind": "phase_crossover", "omega_rad_s": c.omega, "gain_margin": c.value}
                    for c in m.all_phase_crossings]
            + [{"kind": "gain_crossover", "omega_rad_s": c.omega, "phase_margin_deg": c.value}
               for c in m.all_gain_crossings],
        },
        "loop_gain_range": None if not gain_range or analysis.gain_range is None
        else range_json(analysis.gain_range, "k"),
        "pade_order": analysis.pade_order,
        "dt": analysis.model.dt,
        "notes": list(analysis.notes),
    }


def routh_json(routh: RouthResult) -> dict[str, Any]:
    """The Routh part of the JSON document; exact entries as strings like '11/2'."""
    return {
        "coefficients": [_entry(c) for c in routh.coefficients],
        "row_labels": list(routh.row_labels),
        "table": [[_entry(e) for e in row] for row in routh.table],
        "first_column": [_entry(e) for e in routh.first_column],
        "sign_changes": routh.sign_changes,
        "rhp_roots": routh.rhp_roots,
        "jw_roots": routh.jw_roots,
        "lhp_roots": routh.lhp_roots,
        "special_case": routh.special_case,
        "auxiliary_polynomial": None if routh.auxiliary_polynomial is None
        else [_entry(c) for c in routh.auxiliary_polynomial],
        "stable": routh.stable,
        "notes": list(routh.notes),
    }


def loop_gain_range(model: LoopModel) -> ParameterRange:
    """The multipliers k of the loop gain for which 1 + k·L is stable (Routh in k).

    Its finite ends are the gains where the root locus crosses the imaginary axis.
    """
    num, den = model.rational_loop()
    size = max(len(num), len(den))
    num = np.pad(num, (size - len(num), 0))
    den = np.pad(den, (size - len(den), 0))
    coefficients = [f"{d:.12g} + ({n:.12g})*k" for n, d in zip(num, den, strict=True)]
    return stable_parameter_range(coefficients, "k")


def _exact_gain_range(model: LoopModel) -> bool:
    """Routh in k is exact and quick for rational, continuous, moderate-degree loops."""
    return model.dt is None and model.delay == 0 and len(model.loop.den) <= _GAIN_RANGE_DEGREE + 1


def range_json(parameter_range: ParameterRange, parameter: str) -> dict[str, Any]:
    """A parameter range as JSON: open intervals, unbounded ends as ±inf."""
    return {
        "parameter": parameter,
        "intervals": [[-math.inf if low is None else low, math.inf if high is None else high]
                      for low, high in parameter_range.intervals],
        "boundaries": list(parameter_range.boundaries),
        "notes": list(parameter_range.notes),
    }


def _entry(value: Any) -> float | str:
    """An exact Routh entry: a float when it is a representable integer, else its text."""
    if isinstance(value, Fraction | int) and (
            Fraction(value).denominator != 1 or abs(value) > _LARGEST_FLOAT):
        return str(value)
    if isinstance(value, Fraction | int | float):
        return float(value)
    return str(value)


def _dc_gain(num: np.ndarray, den: np.ndarray, dt: float | None) -> float | None:
    """G at s = 0 (z = 1 when discrete); ±inf at an integrator's pole, None for 0/0."""
    point = 0.0 if dt is None else 1.0
    at_num, at_den = float(np.polyval(num, point)), float(np.polyval(den, point))
    if abs(at_den) <= 1e-14 * np.sum(np.abs(den)):
        return math.copysign(math.inf, at_num) if at_num != 0 else None
    return at_num / at_den


def _nyquist_path(model: LoopModel, omega: np.ndarray) -> np.ndarray:
    """L along the Nyquist contour, ω from −∞ to ∞, indented around its boundary poles.

    Continuous loops run up the imaginary axis and pass each pole on it by a small
    semicircle to its right; discrete loops run round the unit circle and pass each pole
    on it by a small outward semicircle. Either way the pole counts as stable and the
    arcs at infinity come out with the right direction and angle.
    """
    loop = model.loop
    poles = np.roots(loop.den) if len(loop.den) > 1 else np.zeros(0)
    scale = np.max(np.abs(poles), initial=1.0)
    if model.dt is None:
        params = np.concatenate([-omega[::-1], omega])
        centers = sorted({round(p.imag, 12) for p in poles if abs(p.real) <= 1e-9 * scale})
        radius = 1e-3 * omega[0]

        def on_path(q: np.ndarray) -> np.ndarray:
            return 1j * q

        def detour(center: float, phi: np.ndarray) -> np.ndarray:
            return 1j * center + radius * np.exp(1j * phi)
    else:
        params = np.concatenate([-omega[::-1], omega]) * model.dt
        centers = sorted({round(float(np.angle(p)), 12) for p in poles
                          if abs(abs(p) - 1) <= 1e-9 and abs(np.angle(p)) < np.pi - 1e-9})
        radius = 1e-3 * omega[0] * model.dt

        def on_path(q: np.ndarray) -> np.ndarray:
            return np.exp(1j * q)

        def detour(center: float, phi: np.ndarray) -> np.ndarray:
            return np.exp(1j * center) * (1 + radius * np.exp(1j * phi))

    phi = np.linspace(-np.pi / 2, np.pi / 2, 60)
    pieces: list[np.ndarray] = []
    start = 0
    for center in centers:
        index = int(np.searchsorted(params, center))
        segment = params[start:index]
        pieces += [on_path(segment[np.abs(segment - center) > radius]), detour(center, phi)]
        start = index
    tail = params[start:]
    if centers:
        tail = tail[np.abs(tail - centers[-1]) > radius]
    pieces.append(on_path(tail))
    x = np.concatenate(pieces)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = np.polyval(loop.num, x) / np.polyval(loop.den, x)
        if model.dt is None:
            return value * np.exp(-x * loop.delay)
        return value * np.exp(-np.log(x) * loop.delay / model.dt)


def _long_delay(model: LoopModel) -> int:
    """The whole-sample dead time of a discrete loop too long for dense methods, else 0."""
    if model.dt is None or model.delay == 0:
        return 0
    steps = round(model.delay / model.dt)
    return steps if steps + len(model.loop.den) - 1 > DENSE_ORDER else 0


def _bilinear(coefficients: np.ndarray, shifted: bool = False) -> np.ndarray:
    """(1 − w)^n P((1 + w)/(1 − w)) for P of degree n, highest power first.

    ``shifted``: the coefficients are those of P_x(x) = P(1 + x), and z − 1 = 2w/(1 − w)
    is substituted instead: the same polynomial, from the better-conditioned form.
    """
    n = len(coefficients) - 1
    top = np.poly1d([2.0, 0.0] if shifted else [1.0, 1.0])
    result = np.zeros(1)
    for power, c in enumerate(coefficients[::-1]):
        term = np.polymul(top ** power, np.poly1d([-1.0, 1.0]) ** (n - power))
        result = np.polyadd(result, c * np.atleast_1d(term.coeffs))
    return result


def _root_locus(model: LoopModel) -> tuple[np.ndarray, np.ndarray]:
    """Closed-loop roots of den + k·num for loop-gain multipliers k (k = 1: as designed)."""
    num, den = model.rational_loop()
    gains = np.concatenate([[0.0], np.logspace(-3, 3, _LOCUS_POINTS), [1.0]])
    gains = np.unique(gains)
    degree = max(len(den), len(num)) - 1
    roots = np.full((gains.size, degree), np.nan, dtype=complex)
    previous = None
    for index, gain in enumerate(gains):
        current = np.roots(np.polyadd(den, gain * num))
        current = np.pad(current, (0, degree - current.size), constant_values=np.nan)
        if previous is not None:
            current = _match(previous, current)
        roots[index] = current
        previous = current
    return gains, roots


def _match(previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Order ``current`` so each branch continues from its nearest previous root."""
    ordered = np.full_like(current, np.nan)
    free = list(range(current.size))
    for i, root in enumerate(previous):
        if not free or np.isnan(root):
            continue
        distances = [abs(current[j] - root) if not np.isnan(current[j]) else np.inf for j in free]
        ordered[i] = current[free.pop(int(np.argmin(distances)))]
    for i in np.flatnonzero(np.isnan(ordered)):
        if free:
            ordered[i] = current[free.pop(0)]
    return ordered


def _closed_loop_step(model: LoopModel, poles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step of T = L/(1 + L) (Padé for dead time) over about ten slowest time constants.

    A discrete step runs at most 5000 samples, or four dead times if longer, through
    the difference equation of T: its denominator z^N·den + num has few nonzero
    coefficients, so each sample costs O(n) however long N.
    """
    num, den = model.rational_loop()
    closed_den = np.polyadd(den, num)
    s_poles = poles if model.dt is None else np.log(poles[poles != 0].astype(complex)) / model.dt
    decay = [-p.real for p in s_poles if p.real < 0]
    settled = decay and all(p.real < 0 for p in s_poles)
    horizon = 10.0 / min(decay) if settled else 10.0
    horizon = min(max(horizon, 10 * model.delay, 1e-3), 1e4)
    if len(num) > len(closed_den):
        t = np.linspace(0.0, horizon, 2)
        return t, np.full_like(t, np.nan)
    if model.dt is not None:
        samples = max(_STEP_SAMPLES, 4 * round(model.delay / model.dt))
        n = max(2, min(samples, math.ceil(horizon / model.dt)))
        return np.arange(n) * model.dt, _difference_step(num, closed_den, n)
    A, B, C, D = companion(num, closed_den)
    n, h = 2000, horizon / 1999
    # A step is held exactly by a zero-order hold: sampling it loses nothing.
    try:
        sampled = discretize(bare_plant(A, B, C, D), h)
    except NumericalRangeError:  # a tiny dead time's Padé poles: too stiff to draw
        return np.arange(n) * h, np.full(n, np.nan)
    A, B = sampled.Phi, sampled.Gamma0
    x = np.zeros(A.shape[0])
    y = np.full(n, np.nan)
    for k in range(n):
        y[k] = (C @ x)[0] + D[0, 0]
        if not abs(y[k]) < _STEP_LIMIT:  # an unstable loop's step: stop before overflow
            break
        x = A @ x + B[:, 0]
    return np.arange(n) * h, y


def _difference_step(num: np.ndarray, den: np.ndarray, n: int) -> np.ndarray:
    """First ``n`` samples of the unit step through num(z)/den(z) (deg num <= deg den).

    den[0]·y[k] = Σ num_i·r[k − (D − deg num) − i] − Σ_{j ≥ 1} den_j·y[k − j], with
    r[k] = 1 for k >= 0, over the nonzero coefficients only. An unstable loop's step
    stops (NaN after) once |y| passes ``_STEP_LIMIT``, before it overflows.
    """
    lag = len(den) - len(num)
    num_total = np.cumsum(num)  # Σ of the num_i already switched on at each lag
    taps = [(j, float(den[j])) for j in np.flatnonzero(den[1:]) + 1]
    y = np.full(n, np.nan)
    for k in range(n):
        on = k - lag
        forced = float(num_total[min(on, len(num) - 1)]) if on >= 0 else 0.0
        y[k] = (forced - sum(c * y[k - j] for j, c in taps if j <= k)) / den[0]
        if not abs(y[k]) < _STEP_LIMIT:
            y[k] = np.nan
            break
    return y
