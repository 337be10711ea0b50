"""Report figures: one function per figure, Result -> Figure.

Figures are built on ``matplotlib.figure.Figure`` directly, never through pyplot,
so drawing a report touches no global backend or figure-manager state (it works
headless and inside notebooks alike). ``FIGURES`` maps each name usable in the
experiment's ``report.figures`` to its function.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ctrlrun.report.cascade_figures import CASCADE_FIGURES
from ctrlrun.report.figure_parts import (
    TIME_LABEL,
    draw_constraint,
    draw_limits,
    finish,
    panels,
    placeholder,
    state_label,
)
from ctrlrun.report.hinf_figures import HINF_FIGURES
from ctrlrun.report.law_figures import LAW_FIGURES
from ctrlrun.report.mpc_figures import MPC_FIGURES
from ctrlrun.result import Result, Timeseries

__all__ = [
    "FIGURES",
    "control",
    "error",
    "estimation_error",
    "output_pairs",
    "pid_terms",
    "response",
    "states",
]

_PID_LABELS = {"pid_p": "P term", "pid_i": "I term", "pid_d": "D term"}


def output_pairs(timeseries: Timeseries) -> list[tuple[str, str | None]]:
    """Pair each recorded output with its reference signal.

    Parameters
    ----------
    timeseries : Timeseries
        Recorded signals.

    Returns
    -------
    list of (str, str or None)
        ``(output, reference)`` in signal order: ``y`` with ``r``, ``y2`` with ``r2``
        (or with ``r`` when only one reference exists); None when there is none.
    """
    signals = timeseries.signals
    pairs: list[tuple[str, str | None]] = []
    for name in _numbered(signals, "y"):
        suffix = name[1:]
        if f"r{suffix}" in signals:
            reference: str | None = f"r{suffix}"
        elif "r" in signals:
            reference = "r"
        else:
            reference = None
        pairs.append((name, reference))
    return pairs


def response(result: Result) -> Figure:
    """Reference and output against time, with the settling band.

    Parameters
    ----------
    result : Result
        The run to draw.

    Returns
    -------
    Figure
        One panel per output. The ±2 % band of ``result.settling_band`` is shaded
        on the first panel and the settling time marked when both are known.
    """
    ts = result.timeseries
    pairs = output_pairs(ts)
    if not pairs:
        return placeholder(result, "Response", "no output signal (y) was recorded")
    fig, axes = panels(len(pairs))
    for index, (ax, (output, reference)) in enumerate(zip(axes, pairs, strict=True)):
        if reference is not None:
            ax.plot(ts.t, ts[reference], color="C1", linestyle="--", label=f"reference {reference}")
        measured = f"{output}_measured"
        if measured in ts.signals:
            ax.plot(ts.t, ts[measured], color="C7", linewidth=0.6, alpha=0.6, label="measured")
        ax.plot(ts.t, ts[output], color="C0", linewidth=1.6, label=f"output {output}")
        draw_constraint(ax, result, output)
        if index == 0 and result.settling_band is not None:
            _draw_settling_band(
                ax, result.settling_band, result.metrics, output if len(pairs) > 1 else None
            )
        ax.set_ylabel(f"Output {output}")
        finish(ax)
    axes[0].set_title(f"{result.name}: response")
    axes[-1].set_xlabel(TIME_LABEL)
    return fig


def control(result: Result) -> Figure:
    """Controller output(s) against time, with the actuator limits.

    Parameters
    ----------
    result : Result
        The run to draw.

    Returns
    -------
    Figure
        One panel per input; dashed lines labelled "limit" at the finite ends of
        ``result.output_limits`` (a limit far outside the signal's range is
        written in the panel instead, so it does not flatten the curve).
    """
    ts = result.timeseries
    inputs = _numbered(ts.signals, "u")
    if not inputs:
        return placeholder(result, "Control", "no control signal (u) was recorded")
    fig, axes = panels(len(inputs))
    named = len(result.input_names) == len(inputs)
    for index, (ax, name) in enumerate(zip(axes, inputs, strict=True)):
        values = np.asarray(ts[name], dtype=float)
        ax.plot(ts.t, values, color="C2", linewidth=1.4, label=f"control {name}")
        if not draw_constraint(ax, result, name):
            draw_limits(ax, values, result.output_limits)
        ax.set_ylabel(f"Control {name}: {state_label(result.input_names[index])}" if named
                      else f"Control {name}")
        finish(ax)
    axes[0].set_title(f"{result.name}: control signal")
    axes[-1].set_xlabel(TIME_LABEL)
    return fig


def error(result: Result) -> Figure:
    """Tracking error e = r − y against time.

    Parameters
    ----------
    result : Result
        The run to draw.

    Returns
    -------
    Figure
        One panel per output that has a reference.
    """
    ts = result.timeseries
    pairs = [(y, r) for y, r in output_pairs(ts) if r is not None]
    if not pairs:
        return placeholder(result, "Tracking error", "no output/reference pair was recorded")
    fig, axes = panels(len(pairs))
    for ax, (output, reference) in zip(axes, pairs, strict=True):
        values = np.asarray(ts[reference], dtype=float) - np.asarray(ts[output], dtype=float)
        ax.axhline(0.0, color="k", linewidth=0.8)
        ax.plot(ts.t, values, color="C3", linewidth=1.4, label=f"e = {reference} − {output}")
        ax.set_ylabel(f"Error {reference} − {output}")
        finish(ax)
    axes[0].set_title(f"{result.name}: tracking error")
    axes[-1].set_xlabel(TIME_LABEL)
    return fig


def pid_terms(result: Result) -> Figure:
    """Proportional, integral and derivative terms against time.

    Parameters
    ----------
    result : Result
        The run to draw.

    Returns
    -------
    Figure
        One panel with every recorded ``pid_*`` column (``pid_p``, ``pid_i``,
        ``pid_d``, or numbered variants such as ``pid_p1``).
    """
    ts = result.timeseries
    names = [name for name in ts.signals if name.startswith("pid_")]
    if not names:
        return placeholder(result, "PID terms", "no PID term (pid_p, pid_i, pid_d) was recorded")
    fig, axes = panels(1)
    ax = axes[0]
    for name in names:
        ax.plot(ts.t, ts[name], linewidth=1.4, label=_pid_label(name))
    ax.axhline(0.0, color="k", linewidth=0.8)
    ax.set_ylabel("Controller term")
    ax.set_xlabel(TIME_LABEL)
    ax.set_title(f"{result.name}: PID terms")
    finish(ax)
    return fig


def states(result: Result) -> Figure:
    """Every plant state against time; its estimate beside it where an observer ran.

    Parameters
    ----------
    result : Result
        The run to draw.

    Returns
    -------
    Figure
        One panel per state: the true state solid, the estimate ``<state>_hat`` dashed.
    """
    ts = result.timeseries
    names = [name for name in result.state_names if name in ts.signals]
    if not names:
        return placeholder(result, "States", "no plant state was recorded")
    fig, axes = panels(len(names))
    for ax, name in zip(axes, names, strict=True):
        ax.plot(ts.t, ts[name], color="C0", linewidth=1.6, label=f"true {name}")
        if f"{name}_hat" in ts.signals:
            ax.plot(ts.t, ts[f"{name}_hat"], color="C1", linestyle="--", linewidth=1.4,
                    label=f"estimate {name}_hat")
        draw_constraint(ax, result, name)
        ax.set_ylabel(state_label(name))
        finish(ax)
    axes[0].set_title(f"{result.name}: states")
    axes[-1].set_xlabel(TIME_LABEL)
    return fig


def estimation_error(result: Result) -> Figure:
    """Estimation error x − x̂ of every estimated state against time.

    Parameters
    ----------
    result : Result
        The run to draw.

    Returns
    -------
    Figure
        One panel per state with an estimate ``<state>_hat``.
    """
    ts = result.timeseries
    names = [name for name in result.state_names if f"{name}_hat" in ts.signals]
    if not names:
        return placeholder(result, "Estimation error", "no observer ran: no estimate recorded")
    fig, axes = panels(len(names))
    for ax, name in zip(axes, names, strict=True):
        values = np.asarray(ts[name], dtype=float) - np.asarray(ts[f"{name}_hat"], dtype=float)
        ax.axhline(0.0, color="k", linewidth=0.8)
        ax.plot(ts.t, values, color="C3", linewidth=1.4, label=f"{name} − {name}_hat")
        ax.set_ylabel(f"Error in {state_label(name)}")
        finish(ax)
    axes[0].set_title(f"{result.name}: estimation error")
    axes[-1].set_xlabel(TIME_LABEL)
    return fig


#: Figure name (as written in ``report.figures``) -> function drawing it.
FIGURES: dict[str, Callable[[Result], Figure]] = {
    "response": response,
    "control": control,
    "error": error,
    "pid_terms": pid_terms,
    "states": states,
    "estimation_error": estimation_error,
}


def _numbered(signals: dict[str, np.ndarray], prefix: str) -> list[str]:
    """Names ``prefix`` or ``prefix<digits>`` in signal order."""
    pattern = re.compile(rf"{re.escape(prefix)}\d*")
    return [name for name in signals if pattern.fullmatch(name)]


def _draw_settling_band(
    ax: Axes,
    band: tuple[float, float],
    metrics: dict[str, float | None],
    output: str | None,
) -> None:
    """Shade the ±2 % band and mark the settling time when finite."""
    final, half_width = (float(value) for value in band)
    if not (math.isfinite(final) and math.isfinite(half_width)):
        return
    label = "±2 % settling band" + (f" ({output})" if output else "")
    ax.axhspan(final - half_width, final + half_width, color="C0", alpha=0.12, label=label)
    settling_time = metrics.get("settling_time")
    if settling_time is not None and math.isfinite(settling_time):
        ax.axvline(settling_time, color="C0", linestyle=":", linewidth=1.0, label="settling time")


def _pid_label(name: str) -> str:
    """Legend text for a ``pid_*`` column."""
    match = re.fullmatch(r"(pid_[pid])(\d*)", name)
    if match is None:
        return name
    base, number = match.groups()
    return _PID_LABELS[base] + (f" {number}" if number else "")


def _loop_figure(name: str) -> Callable[[Result], Figure]:
    """A Result-taking wrapper of a loop figure; a notice where there is no loop analysis."""
    from ctrlrun.report.loop_figures import LOOP_FIGURES

    def draw(result: Result) -> Figure:
        if result.loop_analysis is None:
            return placeholder(result, name, "no linear SISO loop to analyse")
        return LOOP_FIGURES[name](result.loop_analysis, result.name)

    return draw


FIGURES.update({name: _loop_figure(name) for name in
                ("bode", "nyquist", "root_locus", "pole_zero", "closed_loop_step")})
FIGURES.update(MPC_FIGURES)
FIGURES.update(LAW_FIGURES)
FIGURES.update(CASCADE_FIGURES)
FIGURES.update(HINF_FIGURES)
