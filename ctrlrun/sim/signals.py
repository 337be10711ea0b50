"""Reference, disturbance and noise signals sampled on the simulation grid."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ctrlrun.sim.trajectory import trajectory_values
from ctrlrun.spec import signals as spec

__all__ = ["SampledSignals", "evaluate", "reference_preview", "sample_noise", "sample_signals"]


@dataclass(frozen=True)
class SampledSignals:
    """Exogenous signals on the grid ``t`` (s), one row per channel.

    ``r_derivatives`` holds ṙ then r̈ (2 × the reference rows): exact for ``kind:
    trajectory`` references, zero from every other signal (None: no trajectory, all zero).
    """

    t: np.ndarray
    r: np.ndarray
    d_in: np.ndarray
    d_out: np.ndarray
    noise: np.ndarray
    r_before: np.ndarray
    r_derivatives: np.ndarray | None = None

    def with_derivatives(self) -> SampledSignals:
        """The signals a controller with feed-forward reads: r rows [r; ṙ; r̈]."""
        rows = self.r.shape[0]
        derivatives = (np.zeros((2 * rows, self.t.size)) if self.r_derivatives is None
                       else self.r_derivatives)
        return dataclasses.replace(
            self, r=np.vstack([self.r, derivatives]),
            r_before=np.concatenate([self.r_before, np.zeros(2 * rows)]), r_derivatives=None)


def evaluate(signal: object, t: np.ndarray) -> np.ndarray:
    """Values of one signal spec at times ``t`` (s); zero before its start."""
    eps = 1e-9 * max(1.0, float(np.max(np.abs(t))) if t.size else 1.0)
    if isinstance(signal, spec.Table):
        return _table(signal, t)
    if isinstance(signal, spec.Trajectory):
        return trajectory_values(signal, t)[0]
    started = t >= signal.at - eps
    since = np.where(started, t - signal.at, 0.0)
    if isinstance(signal, spec.Step):
        value = np.full_like(t, signal.amplitude)
    elif isinstance(signal, spec.Ramp):
        value = signal.slope * since
    elif isinstance(signal, spec.Sine):
        phase = 2 * np.pi * signal.frequency_hz * since + np.deg2rad(signal.phase_deg)
        value = signal.offset + signal.amplitude * np.sin(phase)
    elif isinstance(signal, spec.Square):
        fraction = np.mod(since + eps, signal.period) / signal.period
        high = fraction < signal.duty_percent / 100.0
        value = signal.offset + np.where(high, signal.amplitude, -signal.amplitude)
    elif isinstance(signal, spec.Pulse):
        position = since if signal.period is None else np.mod(since + eps, signal.period) - eps
        value = np.where(position < signal.width - eps, signal.amplitude, 0.0)
    else:
        raise TypeError(f"unknown signal {signal!r}")
    return np.where(started, value, 0.0)


def _table(signal: spec.Table, t: np.ndarray) -> np.ndarray:
    times = np.asarray(signal.times)
    values = np.asarray(signal.values)
    if signal.interpolation == "linear":
        return np.interp(t, times, values)
    index = np.searchsorted(times, t + 1e-12, side="right") - 1
    return np.where(index >= 0, values[np.clip(index, 0, None)], values[0])


def _total(signals: Sequence[object], t: np.ndarray, channels: int) -> np.ndarray:
    """Each channel's sum of the signals on it, one row per channel."""
    total = np.zeros((channels, t.size))
    for signal in signals:
        total[signal.channel - 1] += evaluate(signal, t)
    return total


def _derivatives(reference: Sequence[object], t: np.ndarray, channels: int
                 ) -> np.ndarray | None:
    """ṙ then r̈ per channel (2·channels rows): the trajectories' exact derivatives; None
    without a trajectory (no memory spent on zeros)."""
    if not any(isinstance(signal, spec.Trajectory) for signal in reference):
        return None
    total = np.zeros((2 * channels, t.size))
    for signal in reference:
        if isinstance(signal, spec.Trajectory):
            values = trajectory_values(signal, t)
            total[signal.channel - 1] += values[1]
            total[channels + signal.channel - 1] += values[2]
    return total


def reference_preview(reference: Sequence[object], channels: int
                      ) -> Callable[[np.ndarray], np.ndarray]:
    """The reference at any times t (s), one row per channel: a controller's preview."""
    return functools.partial(_total, reference, channels=channels)


def sample_signals(
    reference: Sequence[object],
    disturbances: Sequence[object],
    noise: Sequence[spec.GaussianNoise],
    t: np.ndarray,
    sample_time: float,
    *,
    n_inputs: int = 1,
    n_outputs: int = 1,
    reference_channels: int | None = None,
) -> SampledSignals:
    """Sum each group of signals per channel on the grid ``t``; seeded noise.

    ``reference_channels`` is the number of reference rows (the plant's outputs, or its
    inputs for an open-loop controller).
    """
    rows = n_outputs if reference_channels is None else reference_channels
    return SampledSignals(
        t=t,
        r=_total(reference, t, rows),
        d_in=_total([d for d in disturbances if d.enters == "input"], t, n_inputs),
        d_out=_total([d for d in disturbances if d.enters == "output"], t, n_outputs),
        noise=sample_noise(noise, n_outputs, t.size),
        r_before=_total(reference, np.array([-sample_time]), rows)[:, 0],
        r_derivatives=_derivatives(reference, t, rows),
    )


def sample_noise(noise: Sequence[spec.GaussianNoise], n_outputs: int, size: int) -> np.ndarray:
    """Each output's sum of its seeded Gaussian sources over ``size`` samples (rows)."""
    measurement = np.zeros((n_outputs, size))
    for source in noise:
        rng = np.random.default_rng(source.seed)
        measurement[source.channel - 1] += source.std * rng.standard_normal(size)
    return measurement
