"""The cascade's figure: each loop's reference against what it measures."""

from __future__ import annotations

from collections.abc import Callable

from matplotlib.figure import Figure

from ctrlrun.report.figure_parts import TIME_LABEL, finish, panels, placeholder, state_label
from ctrlrun.result import Result

__all__ = ["CASCADE_FIGURES", "cascade_loops"]


def cascade_loops(result: Result) -> Figure:
    """One panel per cascade loop, outermost first: its reference ``<name>_ref`` (the
    outer loop's held output, or r) dashed and its measurement ``<name>_y`` solid, in the
    measured signal's unit (known for the library models' names)."""
    ts = result.timeseries
    loops = [loop for loop in result.resolved.get("controller", {}).get("loops", [])
             if f"{loop['name']}_ref" in ts.signals and f"{loop['name']}_y" in ts.signals]
    if not loops:
        return placeholder(result, "Cascade loops", "no cascade loop (<name>_ref, <name>_y) "
                           "was recorded")
    fig, axes = panels(len(loops))
    for ax, loop in zip(axes, loops, strict=True):
        name, measure = loop["name"], loop["measure"]
        rate = 1.0 / loop["sample_time"]
        ax.plot(ts.t, ts[f"{name}_ref"], color="C1", linestyle="--", linewidth=1.4,
                label=f"reference {name}_ref")
        ax.plot(ts.t, ts[f"{name}_y"], color="C0", linewidth=1.6,
                label=f"measured {measure} ({name} loop, {rate:g} Hz)")
        ax.set_ylabel(state_label(measure))
        finish(ax)
    axes[0].set_title(f"{result.name}: cascade loops, outermost first")
    axes[-1].set_xlabel(TIME_LABEL)
    return fig


CASCADE_FIGURES: dict[str, Callable[[Result], Figure]] = {"cascade_loops": cascade_loops}
