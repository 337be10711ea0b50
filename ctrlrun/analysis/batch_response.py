"""The metrics table of many SISO runs on one grid at once, the variants along an axis.

``batched_output_metrics`` gives what ``output_metrics`` gives each run alone (bitwise:
the same floating-point operations on the same values), with the step metrics, error
integrals and control effort taken as array operations over (variants, samples). Step
metrics scan the window once per row for the extremes of blocks of samples; a crossing
or the last exit from the settling band is then looked for in one block per row. A run
on a rare branch (a window with non-finite samples, a step at or after the last sample,
a crossing back into the band the two samples around the last exit do not hold) is
handed to ``output_metrics``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ctrlrun.analysis.response import (
    _CONTROL_METRICS,
    _FINAL_METRICS,
    _INTEGRAL_METRICS,
    _NO_STEP_NOTE,
    _STEP_METRICS,
    _UNSTABLE_NOTE,
    ResponseMetrics,
    _integral_start,
    _late,
    _not_converged_note,
    _tracking_pair,
    _window_notes,
    _window_span,
    output_metrics,
    setpoint_step_window,
)
from ctrlrun.analysis.series import sampled_signal
from ctrlrun.analysis.stepinfo import _NO_STEP_NOTE as _FLAT_NOTE
from ctrlrun.analysis.stepinfo import (
    _NO_STEP_RTOL,
    _RISE_LIMITS,
    _SETTLING_THRESHOLD,
    _control_energy,
    _error_integrals,
    _interpolated_crossing,
    _largest_magnitude,
    _never_reached_note,
    _settled_before_tail,
    _trapezoid_weights,
)
from ctrlrun.spec import signals as signal_spec

__all__ = ["batched_output_metrics"]

# Samples per pass of the integrals (a few variants' rows): the scratch stays in the cache.
_CHUNK_SAMPLES = 80_000
# Samples per block of the extremes scan of the step window.
_BLOCK = 64

# One variant's step and final-value metrics, settling band and notes; None: per variant.
_StepPart = tuple[dict[str, float | None], tuple[float, float] | None, list[str]] | None


def batched_output_metrics(
    t: np.ndarray,
    r: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    reference: Sequence[object],
    disturbances: Sequence[object],
    *,
    closed_loop_stable: Sequence[bool | None],
    y_before_sample: np.ndarray | None = None,
) -> list[ResponseMetrics]:
    """``output_metrics`` of each SISO run sharing the grid, reference and disturbances.

    Parameters
    ----------
    t : numpy.ndarray
        The shared time grid, s, (samples,).
    r : numpy.ndarray
        Reference, one shared row (samples,) or one row per variant (variants, samples).
    y, u : numpy.ndarray
        Output and control, (variants, samples).
    reference, disturbances : sequence
        The experiment's signal specs, shared: they fix the setpoint step's window.
    closed_loop_stable : sequence of bool or None
        Each variant's verdict, as ``output_metrics`` takes it.
    y_before_sample : numpy.ndarray or None, default=None
        y at t_k⁻, (variants, samples), for the value before the step.

    Returns
    -------
    list of ResponseMetrics
        One per variant, equal to ``output_metrics(t, r_i[None], y_i[None], u_i[None],
        reference, disturbances, closed_loop_stable=…, y_before_sample=…)``.
    """
    t = sampled_signal(t, t, "t")[0]
    y, u = np.asarray(y, dtype=float), np.asarray(u, dtype=float)
    stable = list(closed_loop_stable)
    if (y.shape != (len(stable), t.size) or u.shape != y.shape
            or (y_before_sample is not None and np.shape(y_before_sample) != y.shape)):
        raise ValueError(
            f"y, u, y_before_sample: expected (variants, samples) = ({len(stable)}, {t.size}) "
            f"(one closed_loop_stable per variant), got {y.shape}, {u.shape} and "
            f"{None if y_before_sample is None else np.shape(y_before_sample)}")
    rows = np.broadcast_to(np.asarray(r, dtype=float), y.shape)
    window = setpoint_step_window(reference, disturbances, float(t[-1]))

    def alone(i: int) -> ResponseMetrics:
        return output_metrics(t, rows[i][None], y[i][None], u[i][None], reference,
                              disturbances, closed_loop_stable=stable[i],
                              y_before_sample=None if y_before_sample is None
                              else y_before_sample[i][None])

    if _late(t, window) or not stable:  # no step metrics nor integrals: nothing to batch
        return [alone(i) for i in range(y.shape[0])]
    with np.errstate(all="ignore"):  # a diverging row gives inf: it is reported as None
        parts = _step_parts(t, rows, y, y_before_sample, window, stable)
        integrals, effort = _integrals_and_effort(t, rows, y, u, _integral_start(t, window))
        tracking = _tracking(rows, y, reference)
    results = []
    for i, part in enumerate(parts):
        if part is None:
            results.append(alone(i))
            continue
        values, band, notes = part
        values.update(zip(_INTEGRAL_METRICS, integrals[i], strict=True))
        values.update(zip(_CONTROL_METRICS, effort[i], strict=True))
        values.update(tracking[i])
        results.append(ResponseMetrics(values, band, tuple(notes)))
    return results


def _step_parts(t: np.ndarray, r: np.ndarray, y: np.ndarray, y_before: np.ndarray | None,
                window: tuple[float, float] | None, stable: list[bool | None]
                ) -> list[_StepPart]:
    """Each variant's step and final-value part of ``response_metrics``."""
    n = y.shape[0]
    empty = dict.fromkeys((*_STEP_METRICS, *_FINAL_METRICS))
    if window is None:
        final = _finite_list(y[:, -1])
        error = _finite_list(r[:, -1] - y[:, -1])
        return [(dict(empty), None, [_UNSTABLE_NOTE]) if stable[i] is False else
                ({**empty, "steady_state_value": final[i], "steady_state_error": error[i]},
                 None, [_NO_STEP_NOTE]) for i in range(n)]
    measured = _window_parts(t, r, y, y_before, window)
    return [(dict(empty), None, [_UNSTABLE_NOTE]) if stable[i] is False else measured[i]
            for i in range(n)]


def _window_parts(t: np.ndarray, r: np.ndarray, y: np.ndarray, y_before: np.ndarray | None,
                  window: tuple[float, float]) -> list[_StepPart]:
    """``step_info`` of every row on the step window, as ``response_metrics`` reports it."""
    first, last = _window_span(t, window)
    t0, threshold = window[0], _SETTLING_THRESHOLD
    tw, yw = t[first:last + 1], y[:, first:last + 1]
    if tw[0] < t0:  # step_info keeps the samples from t0 on, led by y interpolated at t0
        keep = tw >= t0
        at_t0 = np.array([np.interp(t0, tw, row) for row in yw])
        tw, yw = tw[keep], yw[:, keep]
        if tw.size and t0 < tw[0]:
            tw, yw = np.concatenate(([t0], tw)), np.concatenate((at_t0[:, None], yw), axis=1)
    if tw.size < 2:  # step_info refuses it: let each variant say so
        return [None] * y.shape[0]
    n = yw.shape[0]
    block_max, block_min = _block_extrema(yw)
    y_max, y_min = block_max.max(axis=1), block_min.min(axis=1)
    y_final = yw[:, -1]
    y_initial = yw[:, 0] if y_before is None else _value_at(t, y_before, t0)
    delta = y_final - y_initial
    scale = np.maximum(np.maximum(np.abs(y_initial), np.abs(y_final)),
                       np.maximum(y_max, -y_min))
    covered = np.isfinite(y_max) & np.isfinite(y_min) & np.isfinite(y_initial)
    moved = np.abs(delta) > _NO_STEP_RTOL * scale  # else step_info's "no step"
    rising = delta > 0
    low, high = _RISE_LIMITS
    t_low = _first_crossing(tw, yw, block_max, block_min, y_initial + low * delta, rising)
    t_high = _first_crossing(tw, yw, block_max, block_min, y_initial + high * delta, rising)
    rise_time = t_high - t_low  # NaN where a level is never reached

    band = threshold * np.abs(delta)
    outside = ((block_max - y_final[:, None] > band[:, None])
               | (y_final[:, None] - block_min > band[:, None]))
    ever_outside = outside.any(axis=1)
    last_block = outside.shape[1] - 1 - outside[:, ::-1].argmax(axis=1)
    segment, columns = _blocks(yw, last_block)
    exits = np.abs(segment - y_final[:, None]) > band[:, None]
    k = np.take_along_axis(columns, (_BLOCK - 1 - exits[:, ::-1].argmax(axis=1))[:, None],
                           axis=1)[:, 0]
    converged = ~ever_outside | _settled_before_tail(tw[k], tw)
    settling_time, exit_found = _settling_time(tw, yw, k, y_final, band)
    settling_time = np.where(ever_outside, settling_time - t0, 0.0)
    covered &= ~(moved & ever_outside & converged) | exit_found

    sign = np.where(rising, 1.0, -1.0)
    overshoot_extreme = np.where(rising, y_max - y_final, y_final - y_min)
    undershoot_extreme = np.where(rising, y_initial - y_min, y_max - y_initial)
    overshoot = 100.0 * np.where(overshoot_extreme > 0.0, overshoot_extreme, 0.0) / np.abs(delta)
    undershoot = (100.0 * np.where(undershoot_extreme > 0.0, undershoot_extreme, 0.0)
                  / np.abs(delta))
    i_peak = _first_index_of(yw, block_max, block_min, np.where(rising, y_max, y_min), sign)
    peak = yw[np.arange(n), i_peak]
    peak_time = tw[i_peak] - t0
    final_error = r[:, last] - y_final

    window_notes = _window_notes(t, window)
    not_converged = _not_converged_note(float(t[last]), threshold)
    never_reached = _never_reached_note(high)
    columns_of = zip(covered.tolist(), moved.tolist(), (delta != 0).tolist(),
                     converged.tolist(), rise_time.tolist(), settling_time.tolist(),
                     overshoot.tolist(), undershoot.tolist(), peak.tolist(),
                     peak_time.tolist(), y_final.tolist(), band.tolist(),
                     _finite_list(y_final), _finite_list(final_error), strict=True)
    names = (*_STEP_METRICS, *_FINAL_METRICS)
    parts: list[_StepPart] = []
    for (ok, step, nonzero, settled, rise, settling, over, under, peak_i, peak_t, final,
         width, final_value, error) in columns_of:
        if not ok:
            parts.append(None)
        elif not step:  # step metrics None, the final value kept, a band if Δ ≠ 0
            values = dict.fromkeys(names)
            values.update(steady_state_value=final_value, steady_state_error=error)
            parts.append((values, (final, width) if nonzero else None,
                          [*window_notes, _FLAT_NOTE]))
        elif not settled:
            values = dict.fromkeys(names)
            values.update(peak=peak_i, peak_time=peak_t)
            parts.append((values, None, [*window_notes, not_converged]))
        else:
            rose = math.isfinite(rise)
            values = dict(zip(names, (rise if rose else None, settling, over, under, peak_i,
                                      peak_t, final_value, error), strict=True))
            notes = [*window_notes] if rose else [*window_notes, never_reached]
            parts.append((values, (final, width), notes))
    return parts


def _block_extrema(yw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Largest and smallest sample of each block of ``_BLOCK`` samples (the last block
    may be shorter), (rows, blocks) each; NaN in a block gives NaN."""
    n, m = yw.shape
    full = m // _BLOCK * _BLOCK
    blocks = yw[:, :full].reshape(n, -1, _BLOCK)
    maxima, minima = [blocks.max(axis=2)], [blocks.min(axis=2)]
    if full < m:
        maxima.append(yw[:, full:].max(axis=1, keepdims=True))
        minima.append(yw[:, full:].min(axis=1, keepdims=True))
    return np.concatenate(maxima, axis=1), np.concatenate(minima, axis=1)


def _blocks(yw: np.ndarray, block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row i's samples of its block ``block[i]`` and their column indices, (rows,
    ``_BLOCK``); a short last block repeats its last sample."""
    columns = np.minimum(block[:, None] * _BLOCK + np.arange(_BLOCK), yw.shape[1] - 1)
    return np.take_along_axis(yw, columns, axis=1), columns


def _first_crossing(tw: np.ndarray, yw: np.ndarray, block_max: np.ndarray,
                    block_min: np.ndarray, level: np.ndarray, rising: np.ndarray
                    ) -> np.ndarray:
    """``stepinfo._first_crossing`` of every row: the first sample at or beyond
    ``level`` (above when rising, else below; s·(y − level) ≥ 0 is exactly that
    comparison), interpolated from the one before; NaN where never reached."""
    hit_blocks = np.where(rising[:, None], block_max >= level[:, None],
                          block_min <= level[:, None])
    segment, columns = _blocks(yw, hit_blocks.argmax(axis=1))
    hits = np.where(rising[:, None], segment >= level[:, None], segment <= level[:, None])
    k = np.take_along_axis(columns, hits.argmax(axis=1)[:, None], axis=1)[:, 0]
    rows = np.arange(yw.shape[0])
    before = np.maximum(k - 1, 0)
    crossing = _interpolated_crossing(tw[before], tw[k], yw[rows, before], yw[rows, k], level)
    crossing = np.where(k == 0, tw[0], crossing)
    return np.where(hit_blocks.any(axis=1), crossing, np.nan)


def _settling_time(tw: np.ndarray, yw: np.ndarray, k: np.ndarray, y_final: np.ndarray,
                   band: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Time y re-enters the band after its last exit at sample ``k`` (s, ``step_info``'s
    crossing of the band edge on its side), and whether samples k, k + 1 hold it."""
    rows, after = np.arange(yw.shape[0]), np.minimum(k + 1, yw.shape[1] - 1)
    side = np.sign(yw[rows, k] - y_final)
    level = y_final + side * band
    at_k = -side * (yw[rows, k] - level) >= 0
    at_next = -side * (yw[rows, after] - level) >= 0
    crossing = _interpolated_crossing(tw[k], tw[after], yw[rows, k], yw[rows, after], level)
    return np.where(at_k, tw[k], crossing), at_k | (at_next & (after > k))


def _first_index_of(yw: np.ndarray, block_max: np.ndarray, block_min: np.ndarray,
                    extreme: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """First column where row i takes its ``extreme`` (its max when sign > 0, else its
    min): ``np.argmax(sign * y)``, found in the first block holding it."""
    blocks = np.where(sign[:, None] > 0, block_max, block_min) == extreme[:, None]
    segment, columns = _blocks(yw, blocks.argmax(axis=1))
    return np.take_along_axis(columns, (segment == extreme[:, None]).argmax(axis=1)[:, None],
                              axis=1)[:, 0]


def _value_at(t: np.ndarray, rows: np.ndarray, t0: float) -> np.ndarray:
    """``np.interp(t0, t, row)`` of every row: the column at t0 when t0 is a sample."""
    j = int(np.searchsorted(t, t0))
    if j < t.size and t[j] == t0:
        return np.asarray(rows[:, j], dtype=float)
    return np.array([np.interp(t0, t, row) for row in rows])


def _integrals_and_effort(t: np.ndarray, r: np.ndarray, y: np.ndarray, u: np.ndarray,
                          start: float) -> tuple[list, list]:
    """Each row's IAE, ISE, ITAE from ``start`` and its max |u| and control energy,
    ``_finite`` each, a few rows at a time (the scratch stays in the cache)."""
    j = int(np.flatnonzero(t >= start)[0]) if start > t[0] else 0
    weights, all_weights = _trapezoid_weights(t[j:]), _trapezoid_weights(t)
    elapsed_weights = weights * (t[j:] - start)
    n, rows = y.shape[0], max(1, _CHUNK_SAMPLES // t.size)
    iae_ise_itae, effort = np.empty((3, n)), np.empty((2, n))
    error, error_work = np.empty((rows, t.size - j)), np.empty((2, rows, t.size - j))
    effort_work = np.empty((rows, t.size))
    for c in range(0, n, rows):
        k = min(rows, n - c)
        np.subtract(r[c:c + k, j:], y[c:c + k, j:], out=error[:k])
        iae_ise_itae[:, c:c + k] = _error_integrals(weights, elapsed_weights, error[:k],
                                                    error_work[:, :k])
        effort[0, c:c + k] = _largest_magnitude(u[c:c + k])
        effort[1, c:c + k] = _control_energy(all_weights, u[c:c + k], effort_work[:k])
    return _finite_list(iae_ise_itae.T), _finite_list(effort.T)


def _tracking(r: np.ndarray, y: np.ndarray, reference: Sequence[object]
              ) -> list[dict[str, float | None]]:
    """``tracking_errors`` of each SISO row (empty without a trajectory reference)."""
    if not any(isinstance(s, signal_spec.Trajectory) for s in reference):
        return [{}] * y.shape[0]
    rms, largest = _tracking_pair(r - y)
    return [{"tracking_error_rms": a, "tracking_error_max": b}
            for a, b in zip(_finite_list(rms), _finite_list(largest), strict=True)]


def _finite_list(values: np.ndarray) -> list:
    """``response._finite`` of every entry (Python floats, None where not finite), as
    nested lists of the array's shape."""
    return np.where(np.isfinite(values), values + 0.0, None).tolist()
