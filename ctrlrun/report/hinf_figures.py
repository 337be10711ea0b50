"""The H∞ figure: |S| and |T| of the loop as it runs against the weights' bounds."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ctrlrun.report.figure_parts import WIDTH_IN, finish, placeholder
from ctrlrun.result import Result

__all__ = ["HINF_FIGURES", "sensitivity_weights"]


def sensitivity_weights(result: Result) -> Figure:
    """|S| and |T| of the sampled loop (dB) with 1/|W1|, 1/|W3| and γ/|W1|, γ/|W3|.

    The synthesis guarantees |W1·S| ≤ γ and |W3·T| ≤ γ for the continuous design; the
    sampled loop's curves show how far the loop as run keeps to them.
    """
    analysis, design = result.loop_analysis, result.analysis.get("hinf")
    if analysis is None or design is None:
        return placeholder(result, "sensitivity_weights", "no H∞ loop to draw")
    omega, loop = analysis.omega, analysis.loop_response
    gamma = float(design["gamma"])
    weights: Mapping[str, Any] = result.resolved["controller"]["weights"]
    fig = Figure(figsize=(WIDTH_IN, 5.0))
    ax = fig.subplots()
    with np.errstate(divide="ignore"):
        ax.semilogx(omega, _db(1.0 / (1.0 + loop)), color="C0", label="|S|, sampled loop")
        ax.semilogx(omega, _db(loop / (1.0 + loop)), color="C1", label="|T|, sampled loop")
        for name, color, curve in (("W1", "C0", "S"), ("W3", "C1", "T")):
            weight = weights.get(name)
            if weight is None:
                continue
            inverse = 1.0 / np.abs(_evaluate(weight, omega))
            ax.semilogx(omega, _db(inverse), color=color, ls="--", label=f"1/|{name}|")
            ax.semilogx(omega, _db(gamma * inverse), color=color, ls=":",
                        label=f"γ/|{name}| (γ = {gamma:.3g}): bound on |{curve}| of the "
                        "continuous design")
    ax.set_ylim(max(ax.get_ylim()[0], -80.0), min(ax.get_ylim()[1], 40.0))
    ax.set_xlabel("Frequency (rad/s)")
    ax.set_ylabel("Magnitude (dB)")
    ax.set_title(f"{result.name}: sensitivity and complementary sensitivity against the "
                 "weights")
    finish(ax)
    return fig


def _evaluate(weight: Mapping[str, Any], omega: np.ndarray) -> np.ndarray:
    """W(jω) from the weight's num and den."""
    s = 1j * omega
    return np.polyval(weight["num"], s) / np.polyval(weight["den"], s)


def _db(values: np.ndarray) -> np.ndarray:
    return 20.0 * np.log10(np.abs(values))


HINF_FIGURES: dict[str, Callable[[Result], Figure]] = {"sensitivity_weights": sensitivity_weights}
