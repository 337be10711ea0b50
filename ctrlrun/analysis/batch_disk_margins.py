"""The symmetric disk margins of many stable discrete loops at once, as ``disk_margins``.

For a sweep's variants: |S − T|/2 of each loop on the shared grid of
``reported_margins`` (``loop_groups``: the response is evaluated once for both; ω = 0
added), its largest local maxima refined by golden sections on all variants together,
and the winner's frequency polished by bisection on the slope of ln|S − T| to machine
precision, as ``balanced_sensitivity_peak`` polishes its own, so the two agree to
rounding. Loops this does not cover (a continuous loop, dead time, no ``shifted`` form,
1 + L = 0 on the grid, two peaks within 1e-9 of each other, no slope sign change around
the peak) get None: the caller runs ``disk_margins`` for them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ctrlrun.analysis.batch_margins import (
    _BISECTIONS,
    LoopGroup,
    _horner,
    _Response,
    golden_bracket,
    loop_groups,
)
from ctrlrun.analysis.disk_margins import DiskMargins, disk_gain_margin_db, disk_phase_margin_deg
from ctrlrun.analysis.frequency import BALANCED_POLISH_SPAN, Loop, balanced_log_slope

__all__ = ["batched_disk_margins"]

# Local maxima refined per loop, and how close (relative) a runner-up may come.
_PEAKS_REFINED = 6
_TIE_RTOL = 1e-9
_SAME_PEAK_RTOL = 1e-4


def batched_disk_margins(loops: Sequence[Loop], groups: Sequence[LoopGroup] | None = None
                         ) -> list[DiskMargins | None]:
    """The disk margins of each closed-loop-stable loop, or None where not covered.

    ``groups`` are ``loop_groups(loops)``, the responses ``reported_margins`` also reads
    (computed here when None).
    """
    results: list[DiskMargins | None] = [None] * len(loops)
    for group in loop_groups(loops) if groups is None else groups:
        response = group.response
        every = np.arange(len(group.members))
        with np.errstate(divide="ignore", invalid="ignore"):
            values = np.concatenate(
                [_balanced(response, every, np.zeros((every.size, 1))),
                 np.abs(group.d - group.n) / (2.0 * np.abs(group.d + group.n))], axis=1)
            peaks = _group_peaks(response, np.concatenate([[0.0], group.grid]), values)
        for i, (value, omega) in zip(group.members, peaks, strict=True):
            if value is not None:
                alpha = 1.0 / value
                results[i] = DiskMargins(alpha, disk_gain_margin_db(alpha),
                                         disk_phase_margin_deg(alpha), omega)
    return results


def _balanced(response: _Response, rows: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """|S − T|/2 = |d − n|/(2·|d + n|) of the rows at their points (rows of ``omega``)."""
    n, d = response.at(rows, omega)
    return np.abs(d - n) / (2.0 * np.abs(d + n))


def _slope(response: _Response, rows: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """d/dω ln|S − T| of each row at its one point (``balanced_log_slope``)."""
    x = np.expm1(1j * omega * response.h)[:, None]
    dx = 1j * response.h * (x + 1.0)
    n, d = _horner(response.num[rows], x), _horner(response.den[rows], x)
    dn = _horner(_derivative(response.num[rows]), x) * dx
    dd = _horner(_derivative(response.den[rows]), x) * dx
    return balanced_log_slope(n, d, dn, dd)[:, 0]


def _derivative(coefficients: np.ndarray) -> np.ndarray:
    """Each row's polynomial derivative (highest power first, as np.polyder)."""
    size = coefficients.shape[1]
    if size == 1:
        return np.zeros_like(coefficients)
    return coefficients[:, :-1] * np.arange(size - 1, 0, -1)


def _group_peaks(response: _Response, omega: np.ndarray, values: np.ndarray
                 ) -> list[tuple[float | None, float]]:
    """(sup |S − T|/2, where) per loop from its ``values`` on ``omega``, or (None, nan)
    where the batch cannot vouch."""
    n_loops = values.shape[0]
    every = np.arange(n_loops)
    values = np.where(np.isnan(values), 0.0, values)
    covered = np.all(np.isfinite(values), axis=1)
    padded = np.pad(values, ((0, 0), (1, 1)), constant_values=-np.inf)
    local = (padded[:, 1:-1] >= padded[:, :-2]) & (padded[:, 1:-1] >= padded[:, 2:])
    ranked = np.argsort(np.where(local, -values, np.inf), axis=1)[:, :_PEAKS_REFINED]
    rows = np.repeat(every, ranked.shape[1])
    cols = ranked.ravel()
    keep = local[rows, cols]
    rows, cols = rows[keep], cols[keep]
    peak, where = values[rows, cols], omega[cols]
    inner = (cols > 0) & (cols < omega.size - 1)
    refined, at = _golden(response, rows[inner], omega[cols[inner] - 1], omega[cols[inner] + 1])
    peak[inner] = np.maximum(peak[inner], refined)
    where[inner] = np.where(refined >= values[rows[inner], cols[inner]], at, where[inner])
    order = np.lexsort((-peak, rows))  # by loop, the largest first
    rows, peak, where, inner = rows[order], peak[order], where[order], inner[order]
    first = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    best_rows, best, best_at, best_inner = rows[first], peak[first], where[first], inner[first]
    best_at_of = np.full(n_loops, math.nan)
    best_at_of[best_rows] = best_at
    # Another peak (not the same one reached from a neighbouring grid point) that close.
    other = np.abs(where - best_at_of[rows]) > _SAME_PEAK_RTOL * best_at_of[rows]
    runner_up = np.full(n_loops, -np.inf)
    np.maximum.at(runner_up, rows[other], peak[other])
    tied = runner_up[best_rows] >= best * (1.0 - _TIE_RTOL)
    polished, polished_value, bracketed = _polish(response, best_rows[best_inner],
                                                  best_at[best_inner])
    best_at[best_inner], best[best_inner] = polished, polished_value
    good = ~tied
    good[best_inner] &= bracketed
    results: list[tuple[float | None, float]] = [(None, math.nan)] * n_loops
    for row, value, at_omega, ok in zip(best_rows, best, best_at, good, strict=True):
        if ok and covered[row]:
            results[row] = (float(value), float(at_omega))
    return results


def _golden(response: _Response, rows: np.ndarray, a: np.ndarray, b: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """max |S − T|/2 of each row on [a, b] by golden sections, and where."""
    def f(w: np.ndarray) -> np.ndarray:
        return _balanced(response, rows, w[:, None])[:, 0]

    a, b, _, _ = golden_bracket(f, a, b)
    middle = 0.5 * (a + b)
    return f(middle), middle


def _polish(response: _Response, rows: np.ndarray, omega: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each peak's frequency bisected on the slope within the polish span, |S − T|/2
    there, and whether the span brackets the slope's sign change (+ to −)."""
    lo, hi = omega * (1.0 - BALANCED_POLISH_SPAN), omega * (1.0 + BALANCED_POLISH_SPAN)
    bracketed = (_slope(response, rows, lo) > 0.0) & (_slope(response, rows, hi) < 0.0)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        rising = _slope(response, rows, mid) > 0.0
        lo, hi = np.where(rising, mid, lo), np.where(rising, hi, mid)
    middle = 0.5 * (lo + hi)
    return middle, _balanced(response, rows, middle[:, None])[:, 0], bracketed
