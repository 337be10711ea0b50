"""The metrics table of a simulated loop: stepinfo on the setpoint step, integrals."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ctrlrun.analysis.stepinfo import (
    _SETTLING_THRESHOLD,
    control_effort,
    error_integrals,
    step_info,
)
from ctrlrun.spec import signals as signal_spec

__all__ = ["ResponseMetrics", "output_metrics", "response_metrics", "setpoint_step_window",
           "tracking_errors"]

_STEP_METRICS = ("rise_time", "settling_time", "overshoot_percent", "undershoot_percent",
                 "peak", "peak_time")
_FINAL_METRICS = ("steady_state_value", "steady_state_error")
_INTEGRAL_METRICS = ("iae", "ise", "itae")
_CONTROL_METRICS = ("max_abs_control", "control_energy")
_UNSTABLE_NOTE = ("the closed loop is unstable, so the response diverges: step metrics "
                  "and the steady-state value and error are undefined (the error and "
                  "effort integrals cover the run as simulated)")
_NO_STEP_NOTE = "the reference has no step: rise, settling, overshoot and peak are undefined"


@dataclass(frozen=True)
class ResponseMetrics:
    """DESIGN.md's metric names (None where undefined) and notes on how they were taken."""

    values: dict[str, float | None]
    settling_band: tuple[float, float] | None
    notes: tuple[str, ...]


def response_metrics(
    t: np.ndarray,
    r: np.ndarray,
    y: np.ndarray,
    u: np.ndarray | None,
    *,
    step_window: tuple[float, float] | None,
    settling_threshold: float = _SETTLING_THRESHOLD,
    closed_loop_stable: bool | None = None,
    y_before_sample: np.ndarray | None = None,
) -> ResponseMetrics:
    """Step metrics on ``step_window`` (s, the setpoint step until the next event).

    Parameters
    ----------
    t, r, y, u : numpy.ndarray
        Time (s), reference, output and control, one row each; ``u`` None leaves the
        control metrics out (``output_metrics`` gives them per input).
    step_window : tuple of float or None
        ``(start, end)`` of the setpoint step, s; None when the reference has no step.
    settling_threshold : float, default=0.02
        Half-width of the settling band, fraction of the step.
    closed_loop_stable : bool or None, default=None
        The analysis's verdict; False makes every step and steady-state metric None
        (the response diverges), None leaves it to the data.
    y_before_sample : numpy.ndarray or None, default=None
        y at t_k⁻: the value before the step is read from it, as MATLAB's y_init = 0
        for a model at rest, so a biproper plant's jump at the step is part of the
        response.

    Returns
    -------
    ResponseMetrics
        ``values`` by DESIGN.md's names, the settling band and notes.

    Notes
    -----
    ``steady_state_value`` is the final value the step metrics use: y at the end of
    the step window (the last sample without a step); ``steady_state_error`` is r − y
    there. The response has *converged* when every sample in the last 10 % of the
    window lies within the ±2 % band of that final value; otherwise rise, settling,
    overshoot, undershoot and the steady-state value and error are None, with a note
    (peak and peak time stay: they do not depend on the final value). Error integrals
    and control effort always cover the whole run as simulated; a step at or after the
    last sample leaves the step metrics and the error integrals None.
    """
    notes: list[str] = []
    values: dict[str, float | None] = dict.fromkeys((*_STEP_METRICS, *_FINAL_METRICS))
    band = None
    start = _integral_start(t, step_window)
    late = _late(t, step_window)
    if late:
        notes.append(_late_note(start, float(t[-1])))
    elif closed_loop_stable is False:
        notes.append(_UNSTABLE_NOTE)
    elif step_window is None:
        notes.append(_NO_STEP_NOTE)
        values.update(steady_state_value=_finite(y[-1]),
                      steady_state_error=_finite(r[-1] - y[-1]))
    else:
        first, last = _window_span(t, step_window)
        notes.extend(_window_notes(t, step_window))
        initial = None if y_before_sample is None else float(np.interp(start, t, y_before_sample))
        info = step_info(t[first:last + 1], y[first:last + 1], t_start=start, y_initial=initial,
                         settling_threshold=settling_threshold)
        if info.peak is not None and not info.converged:
            notes.append(_not_converged_note(float(t[last]), settling_threshold))
            values.update(peak=info.peak, peak_time=info.peak_time)
        else:
            notes.extend(info.notes)
            values.update({name: getattr(info, name) for name in _STEP_METRICS})
            values.update(steady_state_value=_finite(info.steady_state_value),
                          steady_state_error=_finite(r[last] - info.steady_state_value))
            step = abs(info.steady_state_value - info.initial_value)
            band = (info.steady_state_value, settling_threshold * step) if step > 0 else None
    integrals = (math.nan,) * 3 if late else error_integrals(t, r - y, t_start=start)
    values.update({name: _finite(value) for name, value in zip(_INTEGRAL_METRICS,
                                                                integrals, strict=True)})
    if u is not None:
        values.update({name: _finite(value) for name, value in zip(
            _CONTROL_METRICS, control_effort(t, u), strict=True)})
    return ResponseMetrics(values, band, tuple(notes))


def _integral_start(t: np.ndarray, step_window: tuple[float, float] | None) -> float:
    """Where the error integrals start, s: the setpoint step, else the first sample."""
    return float(t[0]) if step_window is None else step_window[0]


def _late(t: np.ndarray, step_window: tuple[float, float] | None) -> bool:
    """True when the setpoint step comes at or after the last sample."""
    return step_window is not None and step_window[0] >= t[-1] - 1e-9 * max(1.0, abs(t[-1]))


def _window_span(t: np.ndarray, step_window: tuple[float, float]) -> tuple[int, int]:
    """First and last sample index of the step window [start, end) (end included when it
    is the end of the run), to 1e-9 relative of the end time."""
    start, end = step_window
    eps = 1e-9 * max(1.0, abs(end))
    inside = np.flatnonzero((t >= start - eps)
                            & ((t < end - eps) if end < t[-1] else (t <= end + eps)))
    return int(inside[0]), int(inside[-1])


def _window_notes(t: np.ndarray, step_window: tuple[float, float]) -> list[str]:
    """The note that the step metrics stop at the next event, when they do."""
    start, end = step_window
    if end < t[-1]:
        return [f"step metrics measured on [{start:g}, {end:g}) s, up to the next "
                "reference change or disturbance"]
    return []


def _late_note(start: float, t_end: float) -> str:
    """Why a step at or after the last sample leaves the step metrics undefined."""
    return (f"the reference step at {start:g} s comes at or after the end of the run "
            f"({t_end:g} s): rise, settling, overshoot, peak and the error integrals "
            "are undefined")


def _not_converged_note(t_end: float, settling_threshold: float) -> str:
    """Why the final-value metrics of a window that ends too early are undefined."""
    return (f"the response has not converged by t = {t_end:g} s (the last 10 % of the step "
            f"window leaves the ±{100 * settling_threshold:g} % band of its final value): "
            "rise time, settling time, overshoot, undershoot and steady-state value and "
            "error are undefined; lengthen simulation.duration or move the next event")


def output_metrics(
    t: np.ndarray,
    r: np.ndarray,
    y: np.ndarray,
    u: np.ndarray,
    reference: Sequence[object],
    disturbances: Sequence[object],
    *,
    closed_loop_stable: bool | None = None,
    y_before_sample: np.ndarray | None = None,
) -> ResponseMetrics:
    """``response_metrics`` of every output channel, named per channel when several.

    ``r``, ``y`` and ``u`` hold one row per channel. With one output and one input the
    names are DESIGN.md's (``rise_time``); with several outputs the output metrics are
    ``y1.rise_time``, ``y2.rise_time``…, each measured on the step of reference channel
    k (until the next change of any signal), with error r_k − y_k; with several inputs
    the control metrics are ``u1.max_abs_control``, ``u1.control_energy``…
    """
    n_outputs, n_inputs = y.shape[0], u.shape[0]
    t_end = float(t[-1])
    tracking = tracking_errors(r, y, reference)
    if n_outputs == 1 and n_inputs == 1:
        single = response_metrics(t, r[0], y[0], u[0], closed_loop_stable=closed_loop_stable,
                                  step_window=setpoint_step_window(reference, disturbances,
                                                                   t_end),
                                  y_before_sample=_row(y_before_sample, 0))
        single.values.update(tracking)
        return single
    values: dict[str, float | None] = dict(tracking)
    notes: list[str] = []
    for k in range(n_outputs):
        r_k = r[k] if k < r.shape[0] else np.zeros_like(t)
        window = setpoint_step_window(reference, disturbances, t_end, channel=k + 1)
        channel = response_metrics(t, r_k, y[k], None, step_window=window,
                                   closed_loop_stable=closed_loop_stable,
                                   y_before_sample=_row(y_before_sample, k))
        prefix = f"y{k + 1}." if n_outputs > 1 else ""
        values.update({prefix + name: value for name, value in channel.values.items()})
        notes += [f"{prefix.rstrip('.') or 'y'}: {note}" for note in channel.notes]
    for k in range(n_inputs):
        prefix = f"u{k + 1}." if n_inputs > 1 else ""
        effort = dict(zip(_CONTROL_METRICS, control_effort(t, u[k]), strict=True))
        values.update({prefix + name: _finite(value) for name, value in effort.items()})
    return ResponseMetrics(values, None, tuple(notes))


def tracking_errors(r: np.ndarray, y: np.ndarray, reference: Sequence[object]
                    ) -> dict[str, float | None]:
    """``tracking_error_rms`` and ``tracking_error_max`` of e = r − y (rad for a joint) on
    every sample of the run, per channel (``y1.tracking_error_rms``… with several outputs);
    only with a ``kind: trajectory`` reference, where following the path is the point."""
    if not any(isinstance(s, signal_spec.Trajectory) for s in reference):
        return {}
    n_outputs = y.shape[0]
    values: dict[str, float | None] = {}
    for k in range(n_outputs):
        rms, largest = _tracking_pair((r[k] if k < r.shape[0] else 0.0) - y[k])
        prefix = f"y{k + 1}." if n_outputs > 1 else ""
        values[prefix + "tracking_error_rms"] = _finite(rms)
        values[prefix + "tracking_error_max"] = _finite(largest)
    return values


def _tracking_pair(error: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """RMS and largest |e| of ``error`` over its last axis (the samples)."""
    return np.sqrt(np.mean(error**2, axis=-1)), np.max(np.abs(error), axis=-1)


def setpoint_step_window(reference: Sequence[object], disturbances: Sequence[object],
                         t_end: float, channel: int | None = None
                         ) -> tuple[float, float] | None:
    """From the first reference step to the next change of any signal (or ``t_end``), s.

    ``channel`` (1-based) counts only the steps of that reference channel as the start.
    None when the reference has no (non-zero) step.
    """
    steps = [s.at for s in reference if isinstance(s, signal_spec.Step) and s.amplitude != 0
             and channel in (None, s.channel)]
    if not steps:
        return None
    start = min(steps)
    later = [s.at for s in (*reference, *disturbances) if getattr(s, "at", 0.0) > start]
    return start, min(later, default=t_end)


def _row(rows: np.ndarray | None, k: int) -> np.ndarray | None:
    return None if rows is None else rows[k]


def _finite(value: float) -> float | None:
    return float(value) + 0.0 if np.isfinite(value) else None
