"""Figures of a sweep: the responses with their min–max envelope, each metric's
histogram, and each metric against each swept parameter.

Drawing stays bounded whatever the number of variants: the envelope is reduced in
vectorised chunks, and at most ``MAX_CURVES`` responses are drawn (spread evenly over
the variants), plus the first and the worst.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ctrlrun.report.figure_parts import TIME_LABEL, WIDTH_IN, draw_limits, finish, panels
from ctrlrun.report.markdown import format_number, unit_of
from ctrlrun.result import SweepResult, VariantOutcome

__all__ = ["MAX_CURVES", "histogram_figure", "parameter_figure", "response_envelope",
           "responses_figure"]

#: Most responses drawn as curves in the overlay (besides the first and the worst).
MAX_CURVES = 50
# Variants stacked at once for the envelope: bounds memory at 10 000 variants.
_CHUNK = 500
_MAX_BINS = 50
_PANEL_WIDTH_IN = 4.0
_PANEL_HEIGHT_IN = 3.2


def response_envelope(outcomes: Sequence[VariantOutcome]
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pointwise min and max of the responses ``y`` over ``outcomes``.

    Parameters
    ----------
    outcomes : sequence of VariantOutcome
        Variants that have a response (``t`` and ``y`` not None).

    Returns
    -------
    (t, low, high) : tuple of ndarray
        The common grid (s) and the envelope on it. Where every variant shares one
        grid it is that grid; otherwise responses are interpolated linearly onto a
        uniform grid spanning them all, each only within its own time span.
        Non-finite samples are left out; NaN where no variant has a value.
    """
    first = np.asarray(outcomes[0].t, dtype=float)
    shared = all(o.t is outcomes[0].t or np.array_equal(o.t, first) for o in outcomes)
    if shared:
        grid = first
    else:
        start = min(float(o.t[0]) for o in outcomes)
        stop = max(float(o.t[-1]) for o in outcomes)
        grid = np.linspace(start, stop, max(len(o.t) for o in outcomes))
    low = np.full(grid.shape, np.nan)
    high = np.full(grid.shape, np.nan)
    for begin in range(0, len(outcomes), _CHUNK):
        chunk = outcomes[begin:begin + _CHUNK]
        block = (np.vstack([np.asarray(o.y, dtype=float) for o in chunk]) if shared else
                 np.vstack([np.interp(grid, o.t, o.y, left=np.nan, right=np.nan)
                            for o in chunk]))
        block[~np.isfinite(block)] = np.nan
        # fmin/fmax skip NaN (a variant outside its span) without warnings.
        low = np.fmin(low, np.fmin.reduce(block, axis=0))
        high = np.fmax(high, np.fmax.reduce(block, axis=0))
    return grid, low, high


def responses_figure(sweep: SweepResult, worst: int | None = None) -> Figure | None:
    """The responses overlaid on their min–max envelope.

    Parameters
    ----------
    sweep : SweepResult
        The sweep to draw.
    worst : int, optional
        Position in ``sweep.outcomes`` of the worst variant, drawn in red.

    Returns
    -------
    Figure or None
        One panel: the envelope shaded, at most ``MAX_CURVES`` responses spread evenly
        over the variants, the first variant and the worst highlighted; None when no
        variant has a response.
    """
    ran = [i for i, o in enumerate(sweep.outcomes) if o.t is not None and o.y is not None]
    if not ran:
        return None
    outcomes = sweep.outcomes
    grid, low, high = response_envelope([outcomes[i] for i in ran])
    fig, axes = panels(1)
    ax = axes[0]
    ax.fill_between(grid, low, high, color="C0", alpha=0.2, linewidth=0,
                    label=f"min–max envelope of {len(ran)} variants")
    shown = sorted({ran[k] for k in np.linspace(0, len(ran) - 1, min(MAX_CURVES, len(ran)))
                    .round().astype(int)})
    label = "each variant" if len(shown) == len(ran) else f"{len(shown)} variants spread evenly"
    for count, i in enumerate(shown):
        ax.plot(outcomes[i].t, outcomes[i].y, color="C0", linewidth=0.7, alpha=0.5,
                label=label if count == 0 else "_nolegend_")
    ax.plot(outcomes[ran[0]].t, outcomes[ran[0]].y, color="C1", linewidth=1.8,
            label=f"variant {outcomes[ran[0]].index} (first{', worst' if worst == ran[0] else ''})")
    if worst is not None and worst != ran[0] and outcomes[worst].y is not None:
        ax.plot(outcomes[worst].t, outcomes[worst].y, color="C3", linewidth=1.8,
                label=f"variant {outcomes[worst].index} (worst)")
    unit = f" ({sweep.output_unit})" if sweep.output_unit else ""
    ax.set_ylabel(f"Output {sweep.output_name}{unit}")
    ax.set_xlabel(TIME_LABEL)
    ax.set_title(f"{sweep.name}: responses of {len(ran)} variants")
    finish(ax)
    return fig


def histogram_figure(name: str, metric: str, values: np.ndarray,
                     limits: tuple[float | None, float | None]) -> Figure:
    """Histogram of one metric over the variants that ran.

    Parameters
    ----------
    name : str
        The sweep's name, for the title.
    metric : str
        The metric's name (its unit follows from it).
    values : ndarray
        Its value per variant that ran: NaN where undefined, ±inf where infinite; only
        finite values are binned, the others counted in the panel.
    limits : (float or None, float or None)
        The (min, max) of its check, drawn as dashed lines; (None, None) without one.
    """
    finite = values[np.isfinite(values)]
    infinite = int(np.isinf(values).sum())
    undefined = int(np.isnan(values).sum())
    label = f"{finite.size} variants with a finite value"
    if infinite or undefined:
        label += f" (not drawn: {infinite} infinite, {undefined} undefined)"
    fig, axes = panels(1)
    ax = axes[0]
    edges = np.histogram_bin_edges(finite, bins="auto")
    ax.hist(finite, bins=edges if len(edges) <= _MAX_BINS + 1 else _MAX_BINS, color="C0",
            alpha=0.8, label=label)
    for limit in limits:
        if limit is not None and math.isfinite(limit):
            ax.axvline(limit, color="C3", linestyle="--", linewidth=1.0,
                       label=f"limit {format_number(limit)}")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(_metric_label(metric))
    ax.set_ylabel("Variants")
    ax.set_title(f"{name}: distribution of {metric}")
    finish(ax)
    return fig


def parameter_figure(sweep: SweepResult, metric: str, values: np.ndarray,
                     limits: tuple[float | None, float | None]) -> Figure:
    """One metric against each swept parameter, a panel per parameter.

    Parameters
    ----------
    sweep : SweepResult
        The sweep (its ``paths``, ``values`` and each variant's exit code).
    metric : str
        The metric's name.
    values : ndarray
        Its value per variant, in variant order (NaN where undefined or not run);
        non-finite values are not drawn.
    limits : (float or None, float or None)
        The (min, max) of its check, drawn as dashed lines.

    Returns
    -------
    Figure
        Variants whose checks held in blue, those with a failed check as red crosses;
        a grid over one parameter is also joined by a line in parameter order.
    """
    parameters = np.array(sweep.values, dtype=float).reshape(len(sweep.outcomes),
                                                              len(sweep.paths))
    codes = np.array([o.exit_code for o in sweep.outcomes])
    drawn = np.isfinite(values)
    count = len(sweep.paths)
    columns = min(count, 2)
    rows = math.ceil(count / columns)
    fig = Figure(figsize=(max(WIDTH_IN, _PANEL_WIDTH_IN * columns), 1.0 + _PANEL_HEIGHT_IN * rows))
    grid = fig.subplots(rows, columns, sharey=True, squeeze=False)
    line = count == 1 and sweep.mode != "monte_carlo"
    for position, ax in enumerate(grid.flat):
        if position >= count:
            ax.set_visible(False)
            continue
        x = parameters[:, position]
        if line:
            order = np.argsort(x[drawn], kind="stable")
            ax.plot(x[drawn][order], values[drawn][order], color="C0", linewidth=1.0,
                    label="_nolegend_")
        for code, color, marker, label in ((0, "C0", "o", "checks held"),
                                           (1, "C3", "x", "a check failed")):
            chosen = drawn & (codes == code)
            if chosen.any():
                ax.scatter(x[chosen], values[chosen], s=12, color=color, marker=marker,
                           label=label)
        draw_limits(ax, values[drawn], limits)
        ax.set_xlabel(sweep.paths[position])
        ax.set_ylabel(_metric_label(metric))
        finish(ax)
    fig.suptitle(f"{sweep.name}: {metric} against the swept parameters")
    return fig


def _metric_label(metric: str) -> str:
    """A metric's axis label with its unit."""
    unit = unit_of(metric.rpartition(".")[2])
    return f"{metric} ({unit})" if unit else metric
