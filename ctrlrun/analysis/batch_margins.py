"""The reported margins of many stable discrete loops at once, as ``margins`` gives them.

For a sweep's variants: each loop's frequency response on one shared grid (the variants
along the first axis), the sign changes of ln|L| and of sin∠L bracketed there, every
bracket refined by bisection to machine precision on all variants together, and the
sensitivity peak refined by golden sections. The values are ``margins``' own (the same
definitions and choices: MATLAB's closest-to-boundary crossings, the delay margin over
every gain crossover, Ms over ω ∈ [0, π/h]), to rounding. Loops this does not cover (a
continuous loop, whole samples of dead time, no ``shifted`` form, L real everywhere, a
crossover on the critical point) get None: the caller runs ``margins`` for them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ctrlrun.analysis.crossings import RESIDUAL_TOL, merge_near_duplicates
from ctrlrun.analysis.frequency import Loop, _phase_margin_deg

__all__ = ["REPORTED", "LoopGroup", "golden_bracket", "loop_groups", "reported_margins"]

#: The margins a run reports in its metrics (``Margins`` field names).
REPORTED = ("gain_margin", "gain_margin_db", "phase_margin_deg", "delay_margin_s",
            "sensitivity_peak", "gain_crossover_rad_s", "phase_crossover_rad_s")
# Grid points per decade and decades below the slowest mode.
_POINTS_PER_DECADE = 200
_DECADES_BELOW = 3
_BISECTIONS = 70
_GOLDEN_STEPS = 90
_PEAKS_REFINED = 3
# Phase crossover ends (ω = 0, π/h) count unless den vanishes there (as ``margins``).
_POLE_RTOL = 1e-12
_ON_AXIS_DEG = 1e-9
_INVERSE_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
# A crossing: ω (rad/s), n·conj(d), ∠L (rad), |d|/|n| = 1/|L|, and whether d = 0 there.
_Crossing = tuple[float, complex, float, float, bool]


def _horner(coefficients: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Each row's polynomial at that row's points (rows of ``x``), as np.polyval."""
    value = np.zeros(x.shape, dtype=complex)
    for j in range(coefficients.shape[1]):
        value = value * x + coefficients[:, j: j + 1]
    return value


class _Response:
    """n(x), d(x) of rows of loops at x = e^{jωh} − 1 (exactly −2 at π/h)."""

    def __init__(self, num: np.ndarray, den: np.ndarray, h: float) -> None:
        self.num, self.den, self.h, self.nyquist = num, den, h, math.pi / h

    def at(self, rows: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.where(omega == self.nyquist, -2.0 + 0.0j, np.expm1(1j * omega * self.h))
        return _horner(self.num[rows], x), _horner(self.den[rows], x)


@dataclass(frozen=True, eq=False)
class LoopGroup:
    """Loops batched together (indices into the caller's list), their responses, the
    shared grid (rad/s) and n(x), d(x) on it (loops along the first axis)."""

    members: list[int]
    response: _Response
    grid: np.ndarray
    n: np.ndarray
    d: np.ndarray


def loop_groups(loops: Sequence[Loop]) -> list[LoopGroup]:
    """The loops the batch covers, grouped by polynomial sizes and sample time, each
    group's response evaluated once on its grid (shared by the margins and the disk
    margins)."""
    keyed: dict[tuple[int, int, float], list[int]] = {}
    for i, loop in enumerate(loops):
        if loop.dt is not None and not loop.delay and loop.shifted is not None:
            key = (loop.shifted[0].size, loop.shifted[1].size, loop.dt)
            keyed.setdefault(key, []).append(i)
    groups = []
    for (_, _, h), members in keyed.items():
        num = np.array([loops[i].shifted[0] for i in members])
        den = np.array([loops[i].shifted[1] for i in members])
        response, grid = _Response(num, den, h), _grid(num, den, h)
        n, d = response.at(np.arange(len(members)),
                           np.broadcast_to(grid, (len(members), grid.size)))
        groups.append(LoopGroup(members, response, grid, n, d))
    return groups


def reported_margins(loops: Sequence[Loop], groups: Sequence[LoopGroup] | None = None
                     ) -> list[dict[str, float | None] | None]:
    """The reported margins of each closed-loop-stable loop, or None where not covered.

    Every loop must be known stable (the margins of an unstable loop are not reported);
    ``groups`` are ``loop_groups(loops)`` (computed here when None).
    """
    results: list[dict[str, float | None] | None] = [None] * len(loops)
    for group in loop_groups(loops) if groups is None else groups:
        for i, values in zip(group.members, _group_margins(group), strict=True):
            results[i] = values
    return results


def _group_margins(group: LoopGroup) -> list[dict[str, float | None] | None]:
    response, grid, n, d = group.response, group.grid, group.n, group.d
    n_loops = n.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        log_gain = np.log(np.abs(n)) - np.log(np.abs(d))
        product = n * np.conj(d)
        sine = product.imag / (np.abs(n) * np.abs(d))
        sensitivity = np.abs(d) / np.abs(d + n)

    def log_gain_at(rows: np.ndarray, w: np.ndarray) -> np.ndarray:
        a, b = response.at(rows, w)
        return np.log(np.abs(a)) - np.log(np.abs(b))

    def sine_at(rows: np.ndarray, w: np.ndarray) -> np.ndarray:
        a, b = response.at(rows, w)
        return (a * np.conj(b)).imag / (np.abs(a) * np.abs(b))

    with np.errstate(divide="ignore", invalid="ignore"):
        gain_rows, gain_w = _roots(log_gain_at, log_gain, grid)
        phase_rows, phase_w = _roots(sine_at, sine, grid)
        peak, peak_finite = _sensitivity_peak(response, sensitivity, grid)
    covered = [bool(peak_finite[i]) and np.max(np.abs(sine[i][np.isfinite(sine[i])]),
                                                initial=0.0) > 1e-9 for i in range(n_loops)]
    inside = (gain_w > 0.0) & (gain_w < response.nyquist)
    gains = _at_crossings(response, gain_rows, gain_w, inside)
    candidates: list[list[float]] = [[] for _ in range(n_loops)]
    for row, w in zip(phase_rows.tolist(), phase_w.tolist(), strict=True):
        candidates[row].append(w)
    for row, end in zip(*np.nonzero(_pole_free_ends(response.den)), strict=True):
        candidates[row].append((0.0, response.nyquist)[end])
    merged = [merge_near_duplicates(c) for c in candidates]
    rows = np.repeat(np.arange(n_loops), [len(m) for m in merged])
    phases = _at_crossings(response, rows, np.array([w for m in merged for w in m]), None)
    # L = −1 nowhere on the grid and not real everywhere; else ``margins`` is run.
    return [_choose(gains.get(i, []), phases.get(i, []), float(peak[i])) if covered[i]
            else None for i in range(n_loops)]


def _at_crossings(response: _Response, rows: np.ndarray, omega: np.ndarray,
                  keep: np.ndarray | None) -> dict[int, list[_Crossing]]:
    """Per row, its crossings (``keep`` of them; ascending ω as given) with L there: the
    response at all of them in one evaluation."""
    if keep is not None:
        rows, omega = rows[keep], omega[keep]
    n, d = response.at(rows, omega[:, None])
    n, d = n[:, 0], d[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        product, ratio = n * np.conj(d), np.abs(d) / np.abs(n)
    found: dict[int, list[_Crossing]] = {}
    for crossing in zip(rows.tolist(), omega.tolist(), product.tolist(), np.angle(product).tolist(),
                        ratio.tolist(), (d == 0).tolist(), strict=True):
        found.setdefault(crossing[0], []).append(crossing[1:])
    return found


def _grid(num: np.ndarray, den: np.ndarray, h: float) -> np.ndarray:
    """Shared log grid from three decades below the slowest mode of any loop to π/h."""
    nyquist = math.pi / h
    rates = []
    for coefficients in (num, den):
        if coefficients.shape[1] > 1:
            companion = np.zeros((coefficients.shape[0], coefficients.shape[1] - 1,
                                  coefficients.shape[1] - 1))
            companion[:, 0, :] = -coefficients[:, 1:] / coefficients[:, :1]
            companion[:, 1:, :-1] += np.eye(coefficients.shape[1] - 2)
            x = np.linalg.eigvals(companion).ravel()
            x = x[np.isfinite(x) & (x != -1.0)]
            rates.append(np.abs(np.log1p(x.astype(complex))) / h)
    rate = np.concatenate(rates) if rates else np.zeros(0)
    rate = rate[(rate > 0) & np.isfinite(rate)]
    slowest = min(float(rate.min()) if rate.size else 1.0, nyquist)
    lo = 10.0 ** (math.floor(math.log10(slowest)) - _DECADES_BELOW)
    count = max(2, math.ceil(math.log10(nyquist / lo) * _POINTS_PER_DECADE))
    grid = np.geomspace(lo, nyquist, count)
    grid[-1] = nyquist
    return grid


def _roots(function: Callable[[np.ndarray, np.ndarray], np.ndarray], values: np.ndarray,
           grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(row, ω) of every sign change of ``values`` along the grid, bisected to precision."""
    finite = np.isfinite(values[:, :-1]) & np.isfinite(values[:, 1:])
    change = finite & (np.sign(values[:, :-1]) * np.sign(values[:, 1:]) < 0)
    rows, cols = np.nonzero(change)
    lo, hi = grid[cols].copy(), grid[cols + 1].copy()
    sign_lo = np.sign(values[rows, cols])
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        left = np.sign(function(rows, mid[:, None])[:, 0]) == sign_lo
        lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
    low_value = np.abs(function(rows, lo[:, None])[:, 0])
    high_value = np.abs(function(rows, hi[:, None])[:, 0])
    return rows, np.where(low_value <= high_value, lo, hi)


def _pole_free_ends(den: np.ndarray) -> np.ndarray:
    """(loops, 2): den does not vanish at ω = 0 (x = 0) and at π/h (x = −2)."""
    size = np.sum(np.abs(den), axis=1)
    at_zero = np.abs(den[:, -1])
    at_nyquist = np.abs(np.polynomial.polynomial.polyval(-2.0, den[:, ::-1].T))
    return np.stack([at_zero > _POLE_RTOL * size, at_nyquist > _POLE_RTOL * size], axis=1)


def _sensitivity_peak(response: _Response, values: np.ndarray, grid: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """max |S| over [0, π/h] per loop (grid maxima refined), and whether it is finite."""
    n_loops = values.shape[0]
    zero = np.abs(response.den[:, -1]) / np.abs(response.den[:, -1] + response.num[:, -1])
    values = np.concatenate([zero[:, None], values], axis=1)
    omega = np.concatenate([[0.0], grid])
    values = np.where(np.isnan(values), 0.0, values)
    finite = np.all(np.isfinite(values), axis=1)
    padded = np.pad(values, ((0, 0), (1, 1)), constant_values=-np.inf)
    local = (padded[:, 1:-1] >= padded[:, :-2]) & (padded[:, 1:-1] >= padded[:, 2:])
    ranked = np.argsort(np.where(local, -values, np.inf), axis=1)[:, :_PEAKS_REFINED]
    best = values.max(axis=1)
    rows = np.repeat(np.arange(n_loops), ranked.shape[1])
    cols = ranked.ravel()
    inner = local[rows, cols] & (cols > 0) & (cols < omega.size - 1)
    rows, cols = rows[inner], cols[inner]
    a, b = omega[cols - 1], omega[cols + 1]

    def s(w: np.ndarray) -> np.ndarray:
        n, d = response.at(rows, w[:, None])
        return (np.abs(d) / np.abs(d + n))[:, 0]

    a, b, fc, fe = golden_bracket(s, a, b)
    refined = np.maximum(np.maximum(fc, fe), s(0.5 * (a + b)))
    np.maximum.at(best, rows, refined)
    return best, finite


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
        best = int(np.argmin([abs(math.log(r)) for _, r in phases]))
        phase_crossover, gm = phases[best]
        gm_db = 20.0 * math.log10(gm)
    pm, delay = math.inf, math.inf
    if gains:
        pms = [_phase_margin_deg(angle) for _, _, angle, _, _ in gains]
        if min(abs(p) for p in pms) <= _ON_AXIS_DEG:
            return None
        best = int(np.argmin([abs(p) for p in pms]))
        pm, gain_crossover = float(pms[best]), gains[best][0]
        delay = min(math.radians(p % 360.0) / w for p, (w, *_) in zip(pms, gains, strict=True))
    return {"gain_margin": gm, "gain_margin_db": gm_db, "phase_margin_deg": pm,
            "delay_margin_s": delay, "sensitivity_peak": peak,
            "gain_crossover_rad_s": gain_crossover, "phase_crossover_rad_s": phase_crossover}


def golden_bracket(f: Callable[[np.ndarray], np.ndarray], a: np.ndarray, b: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Golden sections towards the maximum of ``f`` on each [a, b] at once: the final
    bracket and f at its two inner points (``_GOLDEN_STEPS`` steps)."""
    c, e = b - _INVERSE_GOLDEN * (b - a), a + _INVERSE_GOLDEN * (b - a)
    fc, fe = f(c), f(e)
    for _ in range(_GOLDEN_STEPS):
        right = fe > fc
        a, b = np.where(right, c, a), np.where(right, b, e)
        c, e = b - _INVERSE_GOLDEN * (b - a), a + _INVERSE_GOLDEN * (b - a)
        fc, fe = f(c), f(e)
    return a, b, fc, fe
