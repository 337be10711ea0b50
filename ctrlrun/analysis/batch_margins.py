"""The reported margins of many stable discrete loops at once, as ``margins`` gives them.

For a sweep's variants, with no frequency grid: on z = e^{jωh}, x = z − 1, the squared
magnitudes |n|², |d|², Re(n·conj d) and Im(n·conj d)/sin(ωh) are real polynomials in
u = |x|² = 4·sin²(ωh/2) ∈ [0, 4] of degree ≤ deg d (``unit_circle_forms``). So every gain
crossover (|n|² = |d|²), every interior phase crossover (Im = 0) and every stationary
point of |S| is a root in (0, 4) of a small polynomial: all of them are eigenvalues of
companion matrices, found for all loops at once, none missed between grid points. Each
is then refined on the exact response (Horner in x, as ``margins`` evaluates it) from a
±1e-10 bracket (±1e-6 where that shows no sign change) to 2e-15 by a secant step
(Illinois steps where that falls short). The values are ``margins``' own (the same
definitions and choices: MATLAB's closest-to-boundary crossings, the delay margin over
every gain crossover, Ms over ω ∈ [0, π/h]), to rounding. Loops this does not cover (a
continuous loop, whole samples of dead time, no ``shifted`` form, L real everywhere, a
crossover on the critical point, a near-double root, a root that does not bracket,
an |S| peak so sharp that ``margins`` pins it to less than 1e-12, Ms > 100) get None:
the caller runs ``margins`` for them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as npp

from ctrlrun.analysis.crossings import (
    RESIDUAL_TOL,
    SLOPE_STEP,
    merge_near_duplicates,
    refine_brackets,
)
from ctrlrun.analysis.frequency import Loop, _phase_margin_deg

__all__ = ["REPORTED", "LoopGroup", "interior_extrema", "loop_groups", "reported_margins",
           "unit_circle_forms"]

#: The margins a run reports in its metrics (``Margins`` field names).
REPORTED = ("gain_margin", "gain_margin_db", "phase_margin_deg", "delay_margin_s",
            "sensitivity_peak", "gain_crossover_rad_s", "phase_crossover_rad_s")
# An eigenvalue counts as a real root when |Im u| <= this · |u|; a complex one nearer
# the axis than _NEAR_REAL_RTOL (a near-double root: touch or no touch) is not covered.
_REAL_RTOL = 1e-7
_NEAR_REAL_RTOL = 1e-3
# Half-widths (relative) of the bracket each root is refined in: the narrow one first
# (the eigenvalues are good to ~1e-14 here), the wide one where it shows no sign change;
# roots nearer each other or an end than _APART are not covered.
_BRACKETS = (1e-10, 1e-6)
_APART = 8e-6
# A refined root is bracketed to this (relative; Brent's in ``margins``: 1e-15 + 4ε).
_SNUG = 2e-15
# A crossing must change its function by this much per e-fold of ω; below _FLAT_SLOPE
# (over ±SLOPE_STEP) it is no crossing (``margins`` drops crossings below 1e-5 as flat:
# well clear of both).
_MIN_SLOPE = 1e-3
_FLAT_SLOPE = 1e-6
# Beyond this Ms (a loop all but unstable, its |S| peak sharp) ``margins``' bounded Brent
# pins the peak value only to ~1e-12 or worse (seen: 1e-12 at Ms 360, 2e-11 at 871).
_SHARP_PEAK = 100.0
# Nor where ln|S| curves more than this per e-fold² at its peak (a light resonance): the
# bounded Brent stops within √ε·ω, the value then off by up to ½·curvature·ε (seen: up
# to 2e-13 below 1e5, up to 2e-10 beyond).
_SHARP_CURVATURE = 2e4
# Points (u = 4·sin²(ωh/2)) where L must be seen non-real for the loop to be covered.
_NON_REAL_PROBES = 4.0 * 10.0 ** -np.arange(0.0, 10.0)
# Phase crossover ends (ω = 0, π/h) count unless den vanishes there (as ``margins``).
_POLE_RTOL = 1e-12
_ON_AXIS_DEG = 1e-9
# A crossing: ω (rad/s), n·conj(d), ∠L (rad), |d|/|n| = 1/|L|, and whether d = 0 there.
_Crossing = tuple[float, complex, float, float, bool]
# Rows of loops and their values at one frequency each: (rows, ω) -> values.
_RowFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _horner(coefficients: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Each row's polynomial at that row's points (rows of ``x``), as np.polyval."""
    value = np.zeros(x.shape, dtype=complex)
    for j in range(coefficients.shape[1]):
        value = value * x + coefficients[:, j: j + 1]
    return value


def _derivative(coefficients: np.ndarray) -> np.ndarray:
    """Each row's polynomial derivative (highest power first, as np.polyder)."""
    size = coefficients.shape[1]
    if size == 1:
        return np.zeros_like(coefficients)
    return coefficients[:, :-1] * np.arange(size - 1, 0, -1)


class _Response:
    """n(x), d(x) of rows of loops at x = e^{jωh} − 1 (exactly −2 at π/h)."""

    def __init__(self, num: np.ndarray, den: np.ndarray, h: float) -> None:
        self.num, self.den, self.h, self.nyquist = num, den, h, math.pi / h
        self.dnum, self.dden = _derivative(num), _derivative(den)

    def at(self, rows: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """n and d of each row at its one frequency (1-D arrays alike)."""
        x = np.where(omega == self.nyquist, -2.0 + 0.0j, np.expm1(1j * omega * self.h))
        return _horner(self.num[rows], x[:, None])[:, 0], _horner(self.den[rows], x[:, None])[:, 0]

    def slopes(self, rows: np.ndarray, omega: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """n, d and their ω-derivatives (per rad/s) of each row at its one interior
        frequency (``_num_den_slopes``)."""
        x = np.expm1(1j * omega * self.h)[:, None]
        dx = 1j * self.h * (x + 1.0)
        n, d = _horner(self.num[rows], x), _horner(self.den[rows], x)
        dn, dd = _horner(self.dnum[rows], x) * dx, _horner(self.dden[rows], x) * dx
        return n[:, 0], d[:, 0], dn[:, 0], dd[:, 0]


@dataclass(frozen=True, eq=False)
class LoopGroup:
    """Loops batched together (indices into the caller's list), their responses and
    their ``unit_circle_forms`` (loops along the first axis)."""

    members: list[int]
    response: _Response
    forms: dict[str, np.ndarray]


def loop_groups(loops: Sequence[Loop]) -> list[LoopGroup]:
    """The loops the batch covers, grouped by polynomial sizes and sample time, each
    group's forms computed once (shared by the margins and the disk margins)."""
    keyed: dict[tuple[int, int, float], list[int]] = {}
    for i, loop in enumerate(loops):
        if loop.dt is not None and not loop.delay and loop.shifted is not None:
            key = (loop.shifted[0].size, loop.shifted[1].size, loop.dt)
            keyed.setdefault(key, []).append(i)
    groups = []
    for (_, _, h), members in keyed.items():
        num = np.array([loops[i].shifted[0] for i in members])
        den = np.array([loops[i].shifted[1] for i in members])
        with np.errstate(all="ignore"):  # a loop out of range gets non-finite forms: not covered
            forms = unit_circle_forms(num, den)
        groups.append(LoopGroup(members, _Response(num, den, h), forms))
    return groups


def unit_circle_forms(num: np.ndarray, den: np.ndarray) -> dict[str, np.ndarray]:
    """|n|², |d|², Re(n·conj d) ("nn", "dd", "re") and Im(n·conj d)/sin(ωh) ("im") on
    z = e^{jωh} as ascending polynomials in u = |z − 1|² = 4·sin²(ωh/2), per row.

    With x = z − 1 and x̄ its conjugate, x + x̄ = −u and x·x̄ = u, so x^i·x̄^k + x^k·x̄^i
    and (x^i·x̄^k − x^k·x̄^i)/(x − x̄) are polynomials in u with integer coefficients
    (power sums and complete homogeneous sums of x, x̄); their degree is max(i, k).
    ``num``, ``den``: rows of coefficients in x, highest power first.
    """
    size = max(num.shape[1], den.shape[1])
    a = np.pad(num[:, ::-1], ((0, 0), (0, size - num.shape[1])))
    b = np.pad(den[:, ::-1], ((0, 0), (0, size - den.shape[1])))
    symmetric, antisymmetric = _bilinear_tensors(size)

    def form(p: np.ndarray, q: np.ndarray, tensor: np.ndarray) -> np.ndarray:
        # Summed term by term in a fixed order, not by a matrix product: BLAS may sum a
        # row otherwise when it comes with other rows, and a variant's margins must not
        # depend on the variants batched with it (a sweep's chunks differ by executor).
        outer = (p[:, :, None] * q[:, None, :]).reshape(p.shape[0], size * size)
        total = np.zeros((p.shape[0], size))
        for j in np.flatnonzero(np.any(tensor, axis=1)):
            total += outer[:, j, None] * tensor[j]
        return total

    return {"nn": form(a, a, symmetric), "dd": form(b, b, symmetric),
            "re": form(a, b, symmetric), "im": form(a, b, antisymmetric)}


def _bilinear_tensors(size: int) -> tuple[np.ndarray, np.ndarray]:
    """(size², size) maps from the products a_i·b_k to the u-coefficients of
    Re(x^i·x̄^k) and of Im(x^i·x̄^k)/Im(x)."""
    s, p = np.array([0.0, -1.0]), np.array([0.0, 1.0])  # x + x̄ and x·x̄ in u
    power = [np.array([2.0]), s]  # x^m + x̄^m
    complete = [np.array([1.0]), s]  # (x^{m+1} − x̄^{m+1})/(x − x̄)
    for _ in range(2, size):
        power.append(npp.polysub(npp.polymul(s, power[-1]), npp.polymul(p, power[-2])))
        complete.append(npp.polysub(npp.polymul(s, complete[-1]), npp.polymul(p, complete[-2])))
    symmetric, antisymmetric = np.zeros((size, size, size)), np.zeros((size, size, size))
    for i in range(size):
        for k in range(size):
            low, gap = min(i, k), abs(i - k)
            c = npp.polymul(npp.polypow(p, low), power[gap] / 2.0)
            symmetric[i, k, : c.size] = c
            if gap:
                c = np.sign(i - k) * npp.polymul(npp.polypow(p, low), complete[gap - 1])
                antisymmetric[i, k, : c.size] = c
    return symmetric.reshape(size * size, size), antisymmetric.reshape(size * size, size)


def reported_margins(loops: Sequence[Loop], groups: Sequence[LoopGroup] | None = None
                     ) -> list[dict[str, float | None] | None]:
    """The reported margins of each closed-loop-stable loop, or None where not covered.

    Every loop must be known stable (the margins of an unstable loop are not reported);
    ``groups`` are ``loop_groups(loops)`` (computed here when None).
    """
    results: list[dict[str, float | None] | None] = [None] * len(loops)
    for group in loop_groups(loops) if groups is None else groups:
        with np.errstate(all="ignore"):  # rows out of range are found non-finite: not covered
            found = _group_margins(group)
        for i, values in zip(group.members, found, strict=True):
            results[i] = values
    return results


def _group_margins(group: LoopGroup) -> list[dict[str, float | None] | None]:
    response, forms = group.response, group.forms
    n_loops = len(group.members)

    def log_gain_at(rows: np.ndarray, w: np.ndarray) -> np.ndarray:
        a, b = response.at(rows, w)
        return np.log(np.abs(a)) - np.log(np.abs(b))

    def sine_at(rows: np.ndarray, w: np.ndarray) -> np.ndarray:
        a, b = response.at(rows, w)
        return (a * np.conj(b)).imag / (np.abs(a) * np.abs(b))

    def sensitivity_at(rows: np.ndarray, w: np.ndarray) -> np.ndarray:
        a, b = response.at(rows, w)
        return np.abs(b) / np.abs(b + a)

    def sensitivity_slope(rows: np.ndarray, w: np.ndarray) -> np.ndarray:
        a, b, da, db = response.slopes(rows, w)
        return (db / b - (db + da) / (b + a)).real

    with np.errstate(divide="ignore", invalid="ignore"):
        gain_rows, gain_w, unsure = refined_roots(forms["nn"] - forms["dd"], response,
                                                  log_gain_at)
        phase_rows, phase_w, unsure_phase = refined_roots(forms["im"], response, sine_at)
        closed = forms["dd"] + forms["nn"] + 2.0 * forms["re"]
        peak_rows, peak_w, unsure_peak = interior_extrema(forms["dd"], closed, response,
                                                          sensitivity_slope)
        peak_values = sensitivity_at(peak_rows, peak_w)
        every = np.arange(n_loops)
        ends = [sensitivity_at(every, np.full(n_loops, w)) for w in (0.0, response.nyquist)]
        probes = np.repeat(every, _NON_REAL_PROBES.size)
        sines = sine_at(probes, np.tile(2.0 * np.arcsin(np.sqrt(_NON_REAL_PROBES) / 2.0)
                                        / response.h, n_loops))
    peak = np.maximum(ends[0], ends[1])
    np.maximum.at(peak, peak_rows, peak_values)
    winner = peak_values == peak[peak_rows]  # an interior maximum is the peak
    curvature = np.zeros(n_loops)
    curvature[peak_rows[winner]] = _log_curvature(sensitivity_slope, peak_rows[winner],
                                                  peak_w[winner])
    non_real = np.zeros(n_loops)
    np.maximum.at(non_real, probes, np.where(np.isfinite(sines), np.abs(sines), 0.0))
    covered = (~(unsure | unsure_phase | unsure_peak) & (peak <= _SHARP_PEAK)
               & (curvature <= _SHARP_CURVATURE)
               & np.isfinite(ends[0]) & np.isfinite(ends[1]) & (non_real > 1e-9))
    gains = _at_crossings(response, gain_rows, gain_w)
    candidates: list[list[float]] = [[] for _ in range(n_loops)]
    for row, w in zip(phase_rows.tolist(), phase_w.tolist(), strict=True):
        candidates[row].append(w)
    for row, end in zip(*np.nonzero(_pole_free_ends(response.den)), strict=True):
        candidates[row].append((0.0, response.nyquist)[end])
    merged = [merge_near_duplicates(c) for c in candidates]
    rows = np.repeat(np.arange(n_loops), [len(m) for m in merged])
    phases = _at_crossings(response, rows, np.array([w for m in merged for w in m]))
    # L = −1 nowhere on the axis and not real everywhere; else ``margins`` is run.
    return [_choose(gains.get(i, []), phases.get(i, []), float(peak[i])) if covered[i]
            else None for i in range(n_loops)]


def _log_curvature(slope: _RowFunction, rows: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """|d² ln f / d(ln ω)²| at each row's stationary point from ``slope`` = d ln f/dω
    (central differences over ±1e-6 relative)."""
    step = 1e-6
    change = slope(rows, omega * (1.0 + step)) - slope(rows, omega * (1.0 - step))
    return np.abs(change) * omega / (2.0 * step)


def _polynomial_roots(coefficients: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row, u) of each row's real roots in (0, 4) (ascending coefficients in u), by the
    eigenvalues of companion matrices, and per row whether it is unsure: a complex root
    near the axis there (a near-double root), a root at u = 4 or a polynomial that is
    zero. Each row's zero highest powers are dropped (rows of a degree together), and
    its zero lowest ones (a factor u^k: roots at ω = 0, as of a double integrator's
    phase)."""
    if coefficients.shape[1] == 0:  # the stationary polynomial of constants
        return np.zeros(0, dtype=int), np.zeros(0), np.zeros(coefficients.shape[0], dtype=bool)
    nonzero = coefficients != 0.0
    low = np.argmax(nonzero, axis=1)
    high = coefficients.shape[1] - 1 - np.argmax(nonzero[:, ::-1], axis=1)
    unsure = ~np.any(nonzero, axis=1)
    found_rows, found_u = [np.zeros(0, dtype=int)], [np.zeros(0)]
    for first, last in set(zip(low[~unsure].tolist(), high[~unsure].tolist(), strict=True)):
        if last == first:
            continue
        rows = np.flatnonzero((low == first) & (high == last) & ~unsure)
        c = coefficients[rows, first: last + 1]
        companion = np.zeros((rows.size, last - first, last - first))
        companion[:, 0, :] = -c[:, -2::-1] / c[:, -1:]
        companion[:, 1:, :-1] += np.eye(last - first - 1)
        finite = np.all(np.isfinite(companion), axis=(1, 2))
        unsure[rows[~finite]] = True
        rows, companion = rows[finite], companion[finite]
        try:
            roots = np.linalg.eigvals(companion)
        except np.linalg.LinAlgError:  # QR did not converge for one of them
            unsure[rows] = True
            continue
        magnitude = np.abs(roots)
        inside = (roots.real > 0.0) & (roots.real < 4.0 * (1.0 + _APART))
        real = np.abs(roots.imag) <= _REAL_RTOL * magnitude
        near = inside & ~real & (np.abs(roots.imag) <= _NEAR_REAL_RTOL * magnitude)
        at_end = inside & real & (roots.real > 4.0 * (1.0 - _APART))
        unsure[rows[np.any(near | at_end, axis=1)]] = True
        where, cols = np.nonzero(inside & real & ~at_end)
        found_rows.append(rows[where])
        found_u.append(roots.real[where, cols])
    return np.concatenate(found_rows), np.concatenate(found_u), unsure


def _brackets(response: _Response, rows: np.ndarray, u: np.ndarray, unsure: np.ndarray,
              function: _RowFunction) -> tuple[np.ndarray, ...]:
    """Roots u (per row) as ascending frequencies, each bracketed ±_BRACKETS[0] around,
    or ±_BRACKETS[1] where that shows no sign change of ``function``: (rows, lo, hi,
    function at lo and hi, the half-widths, unsure), rows with two roots nearer than
    _APART marked unsure."""
    omega = 2.0 * np.arcsin(np.sqrt(u) / 2.0) / response.h
    order = np.lexsort((omega, rows))
    rows, omega = rows[order], omega[order]
    close = (rows[1:] == rows[:-1]) & (omega[1:] <= omega[:-1] * (1.0 + _APART))
    unsure = unsure.copy()
    unsure[rows[1:][close]] = True
    width = np.full(omega.shape, _BRACKETS[0])
    lo, hi = omega * (1.0 - width), omega * (1.0 + width)
    f_lo, f_hi = function(rows, lo), function(rows, hi)
    wider = np.flatnonzero(~(np.sign(f_lo) * np.sign(f_hi) < 0))
    if wider.size:
        width[wider] = _BRACKETS[1]
        centre = omega[wider]
        lo[wider], hi[wider] = centre * (1.0 - _BRACKETS[1]), centre * (1.0 + _BRACKETS[1])
        f_lo[wider] = function(rows[wider], lo[wider])
        f_hi[wider] = function(rows[wider], hi[wider])
    return rows, lo, hi, f_lo, f_hi, width, unsure


def refined_roots(coefficients: np.ndarray, response: _Response, function: _RowFunction
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each row's crossings in (0, π/h): the roots in u of ``coefficients`` (ascending),
    refined as roots of ``function`` (the same sign as the polynomial) to 1e-15.

    (rows, ω ascending per row, unsure per row): a row is unsure where a root does not
    bracket a sign change of ``function``, crosses nearly flat (< _MIN_SLOPE per e-fold)
    or is no zero of it (a pole on the axis). A root flat as ``margins`` reads it (its
    slope over ±1e-4 in ln ω below _FLAT_SLOPE) is dropped, as ``margins`` drops it.
    """
    rows, u, unsure = _polynomial_roots(coefficients)
    rows, lo, hi, f_lo, f_hi, width, unsure = _brackets(response, rows, u, unsure, function)
    change = np.sign(f_lo) * np.sign(f_hi) < 0
    good = change & (np.abs(f_hi - f_lo) >= 2.0 * width * _MIN_SLOPE)
    check = np.flatnonzero(change & ~good)
    centre = 0.5 * (lo[check] + hi[check])
    wide = (function(rows[check], centre * math.exp(SLOPE_STEP))
            - function(rows[check], centre * math.exp(-SLOPE_STEP))) / (2.0 * SLOPE_STEP)
    flat = np.zeros(rows.shape, dtype=bool)
    flat[check] = np.abs(wide) < _FLAT_SLOPE
    unsure[rows[~good & ~flat]] = True
    rows = rows[good]
    omega = _polish(function, rows, lo[good], hi[good], f_lo[good], f_hi[good])
    # ``margins`` keeps a root only where |function| < RESIDUAL_TOL (not at a pole).
    unsure[rows[~(np.abs(function(rows, omega)) < RESIDUAL_TOL)]] = True
    return rows, omega, unsure


def interior_extrema(numerator: np.ndarray, denominator: np.ndarray, response: _Response,
                     slope: _RowFunction) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each row's interior local maxima of a ratio P/Q of forms (ascending in u; P, Q > 0
    on the axis): the roots of P'·Q − P·Q' in (0, 4), refined as roots of ``slope``
    (d/dω of ln(P/Q), exact response) to 1e-15 where it falls through zero.

    (rows, ω, unsure per row): minima are dropped; a row is unsure where a root is
    neither (no sign change of ``slope`` across its bracket).
    """
    derivative_p, derivative_q = npp.polyder(numerator, axis=1), npp.polyder(denominator, axis=1)
    stationary = _product(derivative_p, denominator) - _product(numerator, derivative_q)
    # Its top coefficient, of u^(2m − 1) for P, Q of degree m, is m·(p_m·q_m − p_m·q_m) = 0.
    rows, u, unsure = _polynomial_roots(stationary[:, :-1])
    rows, lo, hi, s_lo, s_hi, _, unsure = _brackets(response, rows, u, unsure, slope)
    maximum, minimum = (s_lo > 0.0) & (s_hi < 0.0), (s_lo < 0.0) & (s_hi > 0.0)
    unsure[rows[~(maximum | minimum)]] = True
    rows = rows[maximum]
    omega = _polish(slope, rows, lo[maximum], hi[maximum], s_lo[maximum], s_hi[maximum])
    unsure[rows[~np.isfinite(omega)]] = True
    return rows, omega, unsure


def _polish(function: _RowFunction, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            f_lo: np.ndarray, f_hi: np.ndarray) -> np.ndarray:
    """The root of ``function`` in each bracket (a sign change) to ±_SNUG relative.

    One secant step lands on the root to rounding from a bracket this narrow; where
    ±_SNUG around it shows no sign change, Illinois steps on the whole bracket (which
    from such a landing crawl: halving the stale end's value takes ~20 steps).
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        omega = lo - f_lo * (hi - lo) / (f_hi - f_lo)
    omega = np.where((omega > lo) & (omega < hi), omega, 0.5 * (lo + hi))
    f_below = function(rows, omega * (1.0 - _SNUG))
    f_above = function(rows, omega * (1.0 + _SNUG))
    loose = np.flatnonzero(~(np.sign(f_below) * np.sign(f_above) <= 0.0))
    if loose.size:
        omega[loose] = refine_brackets(lambda w: function(rows[loose], w), lo[loose], hi[loose])
    return omega


def _product(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Row-wise products of ascending polynomials."""
    out = np.zeros((p.shape[0], p.shape[1] + q.shape[1] - 1))
    for i in range(p.shape[1]):
        out[:, i: i + q.shape[1]] += p[:, i: i + 1] * q
    return out


def _at_crossings(response: _Response, rows: np.ndarray, omega: np.ndarray
                  ) -> dict[int, list[_Crossing]]:
    """Per row, its crossings (ascending ω as given) with L there: the response at all
    of them in one evaluation."""
    n, d = response.at(rows, omega)
    with np.errstate(divide="ignore", invalid="ignore"):
        product, ratio = n * np.conj(d), np.abs(d) / np.abs(n)
    found: dict[int, list[_Crossing]] = {}
    for crossing in zip(rows.tolist(), omega.tolist(), product.tolist(), np.angle(product).tolist(),
                        ratio.tolist(), (d == 0).tolist(), strict=True):
        found.setdefault(crossing[0], []).append(crossing[1:])
    return found


def _pole_free_ends(den: np.ndarray) -> np.ndarray:
    """(loops, 2): den does not vanish at ω = 0 (x = 0) and at π/h (x = −2)."""
    size = np.sum(np.abs(den), axis=1)
    at_zero = np.abs(den[:, -1])
    at_nyquist = np.abs(np.polynomial.polynomial.polyval(-2.0, den[:, ::-1].T))
    return np.stack([at_zero > _POLE_RTOL * size, at_nyquist > _POLE_RTOL * size], axis=1)


def _choose(gains: list[_Crossing], candidates: list[_Crossing], peak: float
            ) -> dict[str, float | None] | None:
    """``margins``' choice among the crossings (stable loop), or None on the critical point.

    A phase crossover counts where L is finite, real and negative (``margins``' test).
    """
    phases = [(w, r) for w, value, _, r, pole in candidates
              if not pole and value.real < 0 and abs(value.imag) <= RESIDUAL_TOL * abs(value)]
    gm = gm_db = math.inf
    phase_crossover = gain_crossover = None
    if phases:
        best = min(range(len(phases)), key=lambda k: abs(math.log(phases[k][1])))
        phase_crossover, gm = phases[best]
        gm_db = 20.0 * math.log10(gm)
    pm, delay = math.inf, math.inf
    if gains:
        pms = [_phase_margin_deg(angle) for _, _, angle, _, _ in gains]
        if min(abs(p) for p in pms) <= _ON_AXIS_DEG:
            return None
        best = min(range(len(pms)), key=lambda k: abs(pms[k]))
        pm, gain_crossover = float(pms[best]), gains[best][0]
        delay = min(math.radians(p % 360.0) / w for p, (w, *_) in zip(pms, gains, strict=True))
    return {"gain_margin": gm, "gain_margin_db": gm_db, "phase_margin_deg": pm,
            "delay_margin_s": delay, "sensitivity_peak": peak,
            "gain_crossover_rad_s": gain_crossover, "phase_crossover_rad_s": phase_crossover}
