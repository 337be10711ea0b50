"""The symmetric disk margins of many stable discrete loops at once, as ``disk_margins``.

For a sweep's variants, with no frequency grid: (|S − T|/2)² = |d − n|²/(4·|d + n|²) is
a ratio of polynomials in u = 4·sin²(ωh/2) (``unit_circle_forms``), so its interior
maxima are roots of one polynomial (``interior_extrema``: companion eigenvalues for all
loops at once, each refined on the slope of ln|S − T| to 1e-15, the root
``balanced_sensitivity_peak`` polishes its own peak to); the ends ω = 0 and π/h are the
other candidates. Loops this does not cover (a continuous loop, dead time, no
``shifted`` form, 1 + L = 0 on the axis, two peaks within 1e-9 of each other, a
near-double stationary point, no slope sign change around the peak) get None: the
caller runs ``disk_margins`` for them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ctrlrun.analysis.batch_margins import LoopGroup, _Response, interior_extrema, loop_groups
from ctrlrun.analysis.disk_margins import DiskMargins, disk_gain_margin_db, disk_phase_margin_deg
from ctrlrun.analysis.frequency import BALANCED_POLISH_SPAN, Loop, balanced_log_slope

__all__ = ["batched_disk_margins"]

# How close (relative) a runner-up peak may come before the batch cannot vouch.
_TIE_RTOL = 1e-9


def batched_disk_margins(loops: Sequence[Loop], groups: Sequence[LoopGroup] | None = None
                         ) -> list[DiskMargins | None]:
    """The disk margins of each closed-loop-stable loop, or None where not covered.

    ``groups`` are ``loop_groups(loops)``, the forms ``reported_margins`` also reads
    (computed here when None).
    """
    results: list[DiskMargins | None] = [None] * len(loops)
    for group in loop_groups(loops) if groups is None else groups:
        with np.errstate(divide="ignore", invalid="ignore"):
            peaks = _group_peaks(group)
        for i, (value, omega) in zip(group.members, peaks, strict=True):
            if value is not None:
                alpha = 1.0 / value
                results[i] = DiskMargins(alpha, disk_gain_margin_db(alpha),
                                         disk_phase_margin_deg(alpha), omega)
    return results


def _balanced(response: _Response, rows: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """|S − T|/2 = |d − n|/(2·|d + n|) of each row at its one frequency."""
    n, d = response.at(rows, omega)
    return np.abs(d - n) / (2.0 * np.abs(d + n))


def _slope(response: _Response, rows: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """d/dω ln|S − T| of each row at its one interior frequency (``balanced_log_slope``)."""
    return balanced_log_slope(*response.slopes(rows, omega))


def _group_peaks(group: LoopGroup) -> list[tuple[float | None, float]]:
    """(sup |S − T|/2, where) per loop of the group, or (None, nan) where the batch
    cannot vouch."""
    response, forms = group.response, group.forms
    n_loops = len(group.members)
    every = np.arange(n_loops)
    squares = forms["dd"] + forms["nn"]
    rows, omega, unsure = interior_extrema(squares - 2.0 * forms["re"],
                                           squares + 2.0 * forms["re"], response,
                                           lambda r, w: _slope(response, r, w))
    ends = np.array([0.0, response.nyquist])
    rows = np.concatenate([every, every, rows])
    omega = np.concatenate([np.full(n_loops, ends[0]), np.full(n_loops, ends[1]), omega])
    peak = _balanced(response, rows, omega)
    unsure[rows[~np.isfinite(peak)]] = True  # 1 + L = 0 there
    order = np.lexsort((-peak, rows))  # by loop, the largest first
    rows, peak, omega = rows[order], peak[order], omega[order]
    first = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    best, best_at = peak[first], omega[first]
    second = first + 1
    has_second = (second < rows.size) & (rows[np.minimum(second, rows.size - 1)] == every)
    runner_up = np.where(has_second, peak[np.minimum(second, rows.size - 1)], -np.inf)
    good = ~unsure & ~(runner_up >= best * (1.0 - _TIE_RTOL))
    inner = (best_at > 0.0) & (best_at < response.nyquist)
    # ``balanced_sensitivity_peak`` polishes only a peak its span brackets (+ to −).
    at = np.where(inner, best_at, 1.0)
    good &= ~inner | ((_slope(response, every, at * (1.0 - BALANCED_POLISH_SPAN)) > 0.0)
                      & (_slope(response, every, at * (1.0 + BALANCED_POLISH_SPAN)) < 0.0))
    return [(float(value), float(where)) if ok else (None, math.nan)
            for value, where, ok in zip(best.tolist(), best_at.tolist(), good.tolist(),
                                        strict=True)]
