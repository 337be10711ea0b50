"""Figures of the laws without a linear form: MRAC's gains, model following and V(t),
the sliding surface s(t). Each reads its controller's columns of the timeseries and
draws a notice where they are missing (another controller kind)."""

from __future__ import annotations

from collections.abc import Callable

from matplotlib.figure import Figure

from ctrlrun.report.figure_parts import TIME_LABEL, finish, panels, placeholder
from ctrlrun.result import Result

__all__ = ["LAW_FIGURES", "lyapunov_function", "model_following", "parameter_convergence",
           "sliding_surface"]


def _argument(result: Result) -> dict:
    return result.analysis.get("stability_argument", {})


def parameter_convergence(result: Result) -> Figure:
    """θ̂ and k̂ against time, with the matching gains θ*, k* of a first-order plant."""
    ts = result.timeseries
    if "theta_hat" not in ts.signals:
        return placeholder(result, "parameter convergence", "no adapted gain (an mrac law) "
                           "was recorded")
    argument = _argument(result)
    fig, axes = panels(2)
    for ax, name, label, star in ((axes[0], "theta_hat", "θ̂ (feed-forward gain)", "theta_star"),
                                  (axes[1], "k_hat", "k̂ (feedback gain)", "k_star")):
        ax.plot(ts.t, ts[name], linewidth=1.4, label=label)
        if star in argument:
            ax.axhline(argument[star], color="C3", linestyle="--", linewidth=1.0,
                       label=f"matching value {argument[star]:.4g}")
        ax.set_ylabel(label.split(" ")[0] + " (–)")
        finish(ax)
    axes[0].set_title(f"{result.name}: adapted gains")
    axes[-1].set_xlabel(TIME_LABEL)
    return fig


def model_following(result: Result) -> Figure:
    """y against the reference model's y_m, and the error e = y − y_m."""
    ts = result.timeseries
    if "y_m" not in ts.signals:
        return placeholder(result, "model following", "no reference model output (an mrac "
                           "law) was recorded")
    fig, axes = panels(2)
    axes[0].plot(ts.t, ts["r"], color="0.6", linewidth=1.0, label="r")
    axes[0].plot(ts.t, ts["y_m"], linestyle="--", linewidth=1.4, label="y_m (reference model)")
    axes[0].plot(ts.t, ts["y"], linewidth=1.2, label="y (plant)")
    axes[0].set_ylabel("Output")
    axes[1].plot(ts.t, ts["e"], color="C3", linewidth=1.2, label="e = y − y_m")
    axes[1].set_ylabel("Model error")
    for ax in axes:
        finish(ax)
    axes[0].set_title(f"{result.name}: plant against reference model")
    axes[-1].set_xlabel(TIME_LABEL)
    return fig


def lyapunov_function(result: Result) -> Figure:
    """V(t) = e²/2 + |b|(θ̃²/γ_θ + k̃²/γ_k)/2 along the run, on a log scale."""
    ts = result.timeseries
    if "V" not in ts.signals:
        return placeholder(result, "Lyapunov function", "no V was recorded (an mrac law on a "
                           "first-order plant)")
    fig, axes = panels(1)
    ax = axes[0]
    ax.semilogy(ts.t, ts["V"], linewidth=1.4, label="V = e²/2 + |b|(θ̃²/γ_θ + k̃²/γ_k)/2")
    ax.set_ylabel("V (–)")
    ax.set_xlabel(TIME_LABEL)
    ax.set_title(f"{result.name}: Lyapunov function along the run")
    finish(ax)
    return fig


def sliding_surface(result: Result) -> Figure:
    """s(t) with the boundary layer ±φ, and the reaching time."""
    ts = result.timeseries
    if "s" not in ts.signals:
        return placeholder(result, "sliding surface", "no surface s (a sliding_mode law) was "
                           "recorded")
    phi = float(result.resolved["controller"]["boundary_layer"])
    fig, axes = panels(1)
    ax = axes[0]
    ax.plot(ts.t, ts["s"], linewidth=1.2, label="s = ė + λ·e")
    for sign in (1.0, -1.0):
        ax.axhline(sign * phi, color="C3", linestyle="--", linewidth=1.0,
                   label="boundary layer ±φ" if sign > 0 else "_nolegend_")
    reached = result.metrics.get("reaching_time")
    if reached is not None:
        ax.axvline(reached, color="k", linestyle=":", linewidth=1.0,
                   label=f"reaching time {reached:.4g} s")
    bound = _argument(result).get("reaching_time_bound")
    if bound is not None and bound <= ts.t[-1]:
        ax.axvline(bound, color="C2", linestyle="-.", linewidth=1.0,
                   label=f"bound (|s(0)| − φ)/(η − sup|d|) = {bound:.4g} s")
    ax.set_ylabel("s (m/s)")
    ax.set_xlabel(TIME_LABEL)
    ax.set_title(f"{result.name}: sliding surface")
    finish(ax)
    return fig


#: Figure name -> function, for ``report.figures``.
LAW_FIGURES: dict[str, Callable[[Result], Figure]] = {
    "parameter_convergence": parameter_convergence,
    "model_following": model_following,
    "lyapunov_function": lyapunov_function,
    "sliding_surface": sliding_surface,
}
