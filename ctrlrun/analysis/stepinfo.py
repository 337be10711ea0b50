"""Step-response metrics and error and effort integrals.

The step metrics follow MATLAB's ``stepinfo`` conventions (10-90 % rise time,
2 % settling band, overshoot and undershoot relative to the step size), measured on
the samples given, with linear interpolation between samples for crossing instants.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ctrlrun.analysis.series import sampled_signal

__all__ = ["StepInfo", "control_effort", "error_integrals", "step_info"]

# |y_final - y_initial| at or below this fraction of the signal's size counts as no step.
_NO_STEP_RTOL = 1e-9
# A sample outside the band in this last fraction of the window means "did not settle".
_UNSETTLED_TAIL = 0.1
# MATLAB stepinfo's defaults: the 10-90 % rise and the ±2 % settling band.
_RISE_LIMITS = (0.1, 0.9)
_SETTLING_THRESHOLD = 0.02
_NO_STEP_NOTE = ("no step (|y_final - y_initial| ~ 0): rise, settling, overshoot, "
                 "undershoot and peak undefined")


@dataclass(frozen=True)
class StepInfo:
    """Step-response metrics of one signal; None where undefined.

    Attributes
    ----------
    rise_time : float or None
        Time between the first crossings of the lower and upper rise limits, s.
    settling_time : float or None
        Last exit from the settling band, measured from ``t_start``, s.
    overshoot_percent : float or None
        Largest excursion beyond the final value, percent of the step.
    undershoot_percent : float or None
        Largest excursion against the step direction, percent of the step.
    peak : float or None
        Value of ``y`` at its extreme in the step direction (signed).
    peak_time : float or None
        Time of ``peak``, measured from ``t_start``, s.
    initial_value : float
        Value the step starts from.
    steady_state_value : float
        Value the step goes to.
    notes : tuple of str
        Why any field is None, in words.
    converged : bool
        True when every sample in the last 10 % of the window lies inside the settling
        band around ``steady_state_value``: the window is long enough to read a final
        value from.
    """

    rise_time: float | None
    settling_time: float | None
    overshoot_percent: float | None
    undershoot_percent: float | None
    peak: float | None
    peak_time: float | None
    initial_value: float
    steady_state_value: float
    notes: tuple[str, ...]
    converged: bool = False


def step_info(
    t: ArrayLike,
    y: ArrayLike,
    *,
    t_start: float | None = None,
    y_initial: float | None = None,
    y_final: float | None = None,
    rise_limits: tuple[float, float] = _RISE_LIMITS,
    settling_threshold: float = _SETTLING_THRESHOLD,
) -> StepInfo:
    """Measure rise, settling, overshoot and peak of a step response.

    Parameters
    ----------
    t : array_like
        Sample times, s, strictly increasing; the grid may be non-uniform.
    y : array_like
        Response at ``t``, same length.
    t_start : float, optional
        Instant the step is applied, s; default ``t[0]``. Only samples with
        ``t >= t_start`` are used, plus the interpolated value at ``t_start``.
    y_initial : float, optional
        Value before the step; default ``y`` interpolated at ``t_start``.
    y_final : float, optional
        Value the step goes to; default the last sample.
    rise_limits : tuple of float, default=(0.1, 0.9)
        Fractions of the step between which the rise time is measured.
    settling_threshold : float, default=0.02
        Half-width of the settling band, as a fraction of the step size.

    Returns
    -------
    StepInfo
        ``rise_time``, ``settling_time``, ``overshoot_percent``,
        ``undershoot_percent``, ``peak``, ``peak_time``, ``initial_value``,
        ``steady_state_value``, ``notes`` and ``converged``.

    Raises
    ------
    ValueError
        If ``t`` and ``y`` are not matching 1-D arrays with strictly increasing
        finite times, ``t_start`` leaves fewer than two samples, or a limit is out
        of range.

    Notes
    -----
    With Δ = y_final − y_initial and s = sign(Δ), following MATLAB's ``stepinfo``:

    - rise time: first crossing of y_initial + 0.9Δ minus first crossing of
      y_initial + 0.1Δ, each linearly interpolated between samples;
    - settling time: last instant |y − y_final| leaves 0.02|Δ|, linearly
      interpolated, from ``t_start``; 0 if the response is always inside;
    - overshoot: 100·max(0, max s(y − y_final))/|Δ|;
    - undershoot: 100·max(0, max −s(y − y_initial))/|Δ|;
    - peak: y where s·y is largest (the first such sample).

    Fields are None, with a note, when Δ ≈ 0 (no step), when ``y`` has non-finite
    values, when the upper rise level is never reached, or when a sample in the
    last 10 % of the window lies outside the band (did not settle).

    References
    ----------
    MathWorks, "stepinfo", Control System Toolbox documentation,
    https://www.mathworks.com/help/control/ref/dynamicsystem.stepinfo.html
    """
    t_arr, y_arr = sampled_signal(t, y, "y")
    low, high = rise_limits
    if not 0.0 <= low < high <= 1.0:
        raise ValueError(f"rise_limits: expected 0 <= low < high <= 1, got {rise_limits!r}")
    if not settling_threshold > 0.0:
        raise ValueError(f"settling_threshold: expected > 0, got {settling_threshold!r}")
    t0 = float(t_arr[0]) if t_start is None else float(t_start)
    keep = t_arr >= t0
    tw, yw = t_arr[keep], y_arr[keep]
    if tw.size and t_arr[0] < t0 < tw[0]:
        tw = np.concatenate(([t0], tw))
        yw = np.concatenate(([np.interp(t0, t_arr, y_arr)], yw))
    if tw.size < 2:
        raise ValueError(f"t_start: expected a time before the last sample, got {t0!r}")

    finite = np.isfinite(yw)
    # Defaults: first and last sample; the nearest finite ones if those are not finite.
    ends = yw[finite] if finite.any() else np.zeros(1)
    y_i = float(ends[0] if y_initial is None else y_initial)
    y_f = float(ends[-1] if y_final is None else y_final)
    if not (np.isfinite(y_i) and np.isfinite(y_f)):
        raise ValueError(f"y_initial, y_final: expected finite values, got {y_i!r}, {y_f!r}")

    def undefined(note: str) -> StepInfo:
        return StepInfo(None, None, None, None, None, None, y_i, y_f, (note,))

    if not finite.all():
        return undefined(
            f"y has {int(np.count_nonzero(~finite))} non-finite samples (diverged): "
            "step metrics undefined"
        )
    delta = y_f - y_i
    scale = max(abs(y_i), abs(y_f), float(np.max(np.abs(yw))))
    if abs(delta) <= _NO_STEP_RTOL * scale:
        return undefined(_NO_STEP_NOTE)

    notes: list[str] = []
    sign = float(np.sign(delta))
    t_low = _first_crossing(tw, yw, y_i + low * delta, sign)
    t_high = _first_crossing(tw, yw, y_i + high * delta, sign)
    rise_time = None
    if t_low is None or t_high is None:
        notes.append(_never_reached_note(high))
    else:
        rise_time = t_high - t_low

    band = settling_threshold * abs(delta)
    outside = np.flatnonzero(np.abs(yw - y_f) > band)
    settling_time: float | None
    converged = outside.size == 0 or bool(_settled_before_tail(tw[outside[-1]], tw))
    if outside.size == 0:
        settling_time = 0.0
    elif not converged:
        settling_time = None
        notes.append(
            f"did not settle within the window (outside the {100 * settling_threshold:g} % "
            f"band in the last {100 * _UNSETTLED_TAIL:g} %): settling_time undefined"
        )
    else:
        k = outside[-1]
        side = float(np.sign(yw[k] - y_f))
        # y[k + 1] is inside the band, so the crossing back into it lies in [t[k], t[k + 1]].
        t_exit = _first_crossing(tw[k:], yw[k:], y_f + side * band, -side)
        settling_time = None if t_exit is None else t_exit - t0

    overshoot = 100.0 * max(0.0, float(np.max(sign * (yw - y_f)))) / abs(delta)
    undershoot = 100.0 * max(0.0, float(np.max(-sign * (yw - y_i)))) / abs(delta)
    i_peak = int(np.argmax(sign * yw))
    return StepInfo(
        rise_time=rise_time,
        settling_time=settling_time,
        overshoot_percent=overshoot,
        undershoot_percent=undershoot,
        peak=float(yw[i_peak]),
        peak_time=float(tw[i_peak]) - t0,
        initial_value=y_i,
        steady_state_value=y_f,
        notes=tuple(notes),
        converged=converged,
    )


def error_integrals(
    t: ArrayLike, e: ArrayLike, *, t_start: float = 0.0
) -> tuple[float, float, float]:
    """Integrate |e|, e² and (t − t_start)|e| by the trapezoidal rule.

    Parameters
    ----------
    t : array_like
        Sample times, s, strictly increasing; the grid may be non-uniform.
    e : array_like
        Error signal at ``t``, same length.
    t_start : float, default=0.0
        Start of the integration, s; only samples with ``t >= t_start`` are used.

    Returns
    -------
    iae : float
        Integral of |e| dt.
    ise : float
        Integral of e² dt.
    itae : float
        Integral of (t − t_start)·|e| dt.

    Raises
    ------
    ValueError
        If ``t`` and ``e`` are not matching 1-D arrays with strictly increasing
        finite times.
    """
    tw, e_arr = sampled_signal(t, e, "e")
    if t_start > tw[0]:  # else every sample counts: no copy
        keep = tw >= t_start
        tw, e_arr = tw[keep], e_arr[keep]
    weights = _trapezoid_weights(tw)
    iae, ise, itae = _error_integrals(weights, weights * (tw - t_start), e_arr[None])
    return float(iae[0]), float(ise[0]), float(itae[0])


def control_effort(t: ArrayLike, u: ArrayLike) -> tuple[float, float]:
    """Return the largest |u| and the energy ∫u² dt of u.

    Parameters
    ----------
    t : array_like
        Sample times, s, strictly increasing; the grid may be non-uniform.
    u : array_like
        Control signal at ``t``, same length.

    Returns
    -------
    max_abs_control : float
        Largest |u| over the samples.
    control_energy : float
        Integral of u² dt by the trapezoidal rule.

    Raises
    ------
    ValueError
        If ``t`` and ``u`` are not matching 1-D arrays with strictly increasing
        finite times.
    """
    t_arr, u_arr = sampled_signal(t, u, "u")
    return (float(_largest_magnitude(u_arr[None])[0]),
            float(_control_energy(_trapezoid_weights(t_arr), u_arr[None])[0]))


def _error_integrals(weights: np.ndarray, elapsed_weights: np.ndarray, e: np.ndarray,
                     work: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IAE, ISE and ITAE of each row of ``e`` (rows, samples): |e|, e² and elapsed·|e|
    summed with the ``_trapezoid_weights`` of the grid (``elapsed_weights``: those times
    the time since the start at each sample, s).

    ``work``: scratch of shape (2, *e.shape) to reuse across calls (a batch, chunk by
    chunk: fresh temporaries of that size cost more in page faults than the arithmetic).
    Each row is summed on its own (numpy's sum along contiguous rows; no BLAS nor einsum,
    whose per-row results may depend on the other rows): it gets the same bits alone.
    """
    work = np.empty((2, *np.shape(e))) if work is None else work
    abs_e, terms = np.abs(e, out=work[0]), work[1]
    iae = np.sum(np.multiply(abs_e, weights, out=terms), axis=-1)
    ise = np.sum(np.multiply(terms, abs_e, out=terms), axis=-1)
    itae = np.sum(np.multiply(abs_e, elapsed_weights, out=terms), axis=-1)
    return iae, ise, itae


def _largest_magnitude(u: np.ndarray) -> np.ndarray:
    """max |u| over the last axis, from max and min (no |u| copy; NaN propagates)."""
    return np.maximum(np.max(u, axis=-1), -np.min(u, axis=-1))


def _control_energy(weights: np.ndarray, u: np.ndarray, work: np.ndarray | None = None
                    ) -> np.ndarray:
    """∫u² dt of each row of ``u`` (rows, samples) by the trapezoidal rule, the grid's
    ``_trapezoid_weights`` given; ``work``: scratch of u's shape to reuse."""
    terms = np.multiply(u, weights, out=work)
    return np.sum(np.multiply(terms, u, out=terms), axis=-1)


def _trapezoid_weights(t: np.ndarray) -> np.ndarray:
    """Weights w of the trapezoidal rule on the grid ``t`` (s): ∫f dt = Σ w_k f_k, each
    sample weighted by half the steps beside it; all 0 below two samples."""
    half = 0.5 * np.diff(t)
    weights = np.zeros(t.size)
    weights[:-1] = half
    weights[1:] += half
    return weights


def _never_reached_note(high: float) -> str:
    """Why the rise time is undefined: the upper rise level (fraction of the step) is
    never reached."""
    return f"never reached {100 * high:g} % of the step: rise_time undefined"


def _settled_before_tail(t_last_outside: ArrayLike, tw: np.ndarray) -> ArrayLike:
    """True where the last sample outside the band (at ``t_last_outside``, s) comes before
    the window's last 10 %: the response settled (elementwise)."""
    return t_last_outside < tw[0] + (1.0 - _UNSETTLED_TAIL) * (tw[-1] - tw[0])


def _first_crossing(t: np.ndarray, y: np.ndarray, level: float, sign: float) -> float | None:
    """First interpolated time sign·(y − level) reaches 0, or None."""
    reached = np.flatnonzero(sign * (y - level) >= 0)
    if reached.size == 0:
        return None
    k = int(reached[0])
    if k == 0:
        return float(t[0])
    return float(_interpolated_crossing(t[k - 1], t[k], y[k - 1], y[k], level))


def _interpolated_crossing(t_before: ArrayLike, t_after: ArrayLike, y_before: ArrayLike,
                           y_after: ArrayLike, level: ArrayLike) -> ArrayLike:
    """Time y reaches ``level`` on the line through two samples, s (elementwise)."""
    return t_before + (level - y_before) * (t_after - t_before) / (y_after - y_before)
