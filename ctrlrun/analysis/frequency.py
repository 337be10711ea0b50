"""Frequency response and classical margins of a SISO loop.

The loop ``L`` is a rational function of ``s`` (continuous time) or of ``z``
(discrete time, sample time ``dt``), optionally times an exact dead time
``exp(-jω·delay)``. Crossings are found two ways and the union is kept: as real
roots of polynomials in ω (for discrete loops in the w-plane, ``z = (1 + w)/(1 - w)``,
``w = j·tan(ω·dt/2)``) wherever the condition is rational — always for |L| = 1, which
dead time leaves alone — and as sign changes on a dense grid. Every candidate is
refined on the exact response with Brent's method, so no reported frequency is a
grid point. Discrete responses are evaluated with compensated Horner sums, which
stay exact where fast sampling crowds the poles near z = 1.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize

from ctrlrun.analysis.compensated_horner import polyval_compensated
from ctrlrun.analysis.crossings import (
    RESIDUAL_TOL,
    SLOPE_STEP,
    axis_polynomials,
    flat_note,
    imaginary_part_polynomial,
    merge_near_duplicates,
    polynomial_candidates,
    refine_roots,
    scalar_function,
    sign_change_brackets,
)
from ctrlrun.analysis.delay_line import DENSE_ORDER, characteristic_zero_count

__all__ = [
    "BALANCED_POLISH_SPAN",
    "Crossing",
    "Loop",
    "Margins",
    "balanced_log_slope",
    "balanced_sensitivity_peak",
    "default_frequency_grid",
    "frequency_response",
    "margins",
    "sensitivity_peak",
    "shifted_characteristic",
]

# Search grid: points per decade, and how many decades beyond the outermost corner.
_POINTS_PER_DECADE = 200
_DECADES_BEYOND = 3
# With dead time the phase turns by ω·delay: grid steps keep that turn below this (rad).
_DELAY_PHASE_STEP_RAD = 0.05
# The linear grid that resolves the dead-time phase never has more points than this.
_MAX_LINEAR_POINTS = 200_000
# A gain crossover with |PM| below this (deg) is L = -1: a closed-loop pole on the axis.
_ON_AXIS_DEG = 1e-9
# |den(z)| below this times the sum of |den| coefficients is a pole on the unit circle.
_POLE_RTOL = 1e-12
# Coefficient rounding moving L by more than this (relative) at a crossover gets a note.
_CONDITION_TOL = 1e-9
# Modes with damping ratio below this get a dense cluster of grid points.
_LIGHT_DAMPING = 0.3
# How many local maxima of |S| and |T| are refined.
_PEAKS_REFINED = 6
# The label of the balanced sensitivity |S − T|/2 among the peaks.
_BALANCED = "|S − T|/2"
#: The balanced peak's frequency is polished within this relative span of the search's.
BALANCED_POLISH_SPAN = 1e-6
_UNSTABLE_NOTE = "closed loop unstable: margins measure distance to the boundary only"


@dataclass(frozen=True, eq=False)
class Loop:
    """Open-loop transfer function L of a SISO negative-feedback loop.

    ``L = num/den`` in ``s`` (``dt`` None) or in ``z`` (``dt`` the sample time),
    times ``exp(-jω·delay)``. The closed loop is ``L/(1 + L)``.

    Parameters
    ----------
    num : array_like
        Numerator coefficients, highest power first; leading zeros are dropped.
    den : array_like
        Denominator coefficients, highest power first; not all zero.
    dt : float or None, default=None
        None for a continuous-time loop; else the sample time, s (> 0).
    delay : float, default=0.0
        Exact dead time, s (>= 0), for continuous and discrete loops alike.
    shifted : tuple of array_like or None, default=None
        A discrete loop's ``(num, den)`` again, as polynomials in x = z − 1 (highest
        power first). Fast sampling crowds poles and zeros near z = 1, where
        coefficients in z can no longer pin L down in double precision (a cluster of
        radius r makes den(z) of order r^n while its coefficients are rounded at 1e-16);
        in x the same polynomials are well conditioned (Middleton and Goodwin's delta
        operator, up to the factor h). When given, the response, the closed-loop poles
        and the conditioning are computed from them.

    Raises
    ------
    ValueError
        If a coefficient is not finite, ``den`` is zero, ``dt`` or ``delay`` is out of
        range, or a discrete loop is improper (not causal).
    """

    num: np.ndarray
    den: np.ndarray
    dt: float | None = None
    delay: float = 0.0
    shifted: tuple[np.ndarray, np.ndarray] | None = None

    def __post_init__(self) -> None:
        """Validate, then store float arrays and floats."""
        num = _coefficients(self.num, "num")
        den = _coefficients(self.den, "den")
        if self.shifted is not None:
            if self.dt is None:
                raise ValueError("shifted: expected None for a continuous loop")
            object.__setattr__(self, "shifted", (_coefficients(self.shifted[0], "num"),
                                                 _coefficients(self.shifted[1], "den")))
        if not den.any():
            raise ValueError("den: expected a nonzero polynomial, got all zeros")
        if self.dt is not None and not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt: expected None or a sample time > 0 s, got {self.dt!r}")
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise ValueError(f"delay: expected a dead time >= 0 s, got {self.delay!r}")
        if self.dt is not None and num.size > den.size:
            raise ValueError(
                f"num: expected degree <= {den.size - 1} (a causal discrete loop), "
                f"got degree {num.size - 1}"
            )
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)
        object.__setattr__(self, "dt", None if self.dt is None else float(self.dt))
        object.__setattr__(self, "delay", float(self.delay))

    @classmethod
    def prevalidated(cls, num: np.ndarray, den: np.ndarray, dt: float | None, delay: float,
                  shifted: tuple[np.ndarray, np.ndarray] | None = None) -> Loop:
        """A loop of coefficients already as ``__post_init__`` leaves them, NOT checked.

        The caller vouches for every check of the class docstring: read-only 1-D float
        arrays without leading zeros ([0.0] for a zero num), finite, den nonzero, a
        discrete loop causal, ``dt`` and ``delay`` floats in range. A sweep forms
        thousands of loops and validates them as one stack.
        """
        loop = object.__new__(cls)
        for name, value in (("num", num), ("den", den), ("dt", dt), ("delay", delay),
                            ("shifted", shifted)):
            object.__setattr__(loop, name, value)
        return loop


@dataclass(frozen=True)
class Crossing:
    """One crossover frequency and the margin measured there.

    Attributes
    ----------
    omega : float
        Crossover frequency, rad/s.
    value : float
        Gain margin (ratio) at a phase crossing, or phase margin (deg) at a gain
        crossing.
    """

    omega: float
    value: float


@dataclass(frozen=True)
class Margins:
    """Classical stability margins; ``math.inf`` is infinite, None undefined.

    Attributes
    ----------
    gain_margin : float or None
        1/|L| at the phase crossover whose margin is closest to 0 dB (MATLAB
        ``margin``); inf when there is no phase crossover, None when L is real at
        every frequency (no isolated crossover: undefined).
    gain_margin_db : float or None
        ``20·log10(gain_margin)``; inf or None as ``gain_margin``.
    phase_crossover_rad_s : float or None
        Frequency of ``gain_margin``; None without a phase crossover.
    phase_margin_deg : float
        ``180° + ∠L`` in (-180, 180] at the gain crossover whose margin is closest to
        0° (MATLAB ``margin``); inf when there is no gain crossover.
    gain_crossover_rad_s : float or None
        Frequency of ``phase_margin_deg``; None without a gain crossover.
    delay_margin_s : float
        Smallest extra dead time that puts a closed-loop pole on the imaginary axis
        (unit circle), in seconds also for discrete loops; 0 when the closed loop is
        already unstable (or, with stability undecided, PM <= 0); inf without a gain
        crossover.
    sensitivity_peak : float
        ``Ms = max |1/(1 + L)|`` (infinite if 1 + L vanishes on the axis).
    sensitivity_peak_rad_s : float
        Frequency of ``sensitivity_peak`` (``inf`` when approached as ω → ∞).
    complementary_peak : float
        ``Mt = max |L/(1 + L)|``.
    bandwidth_rad_s : float or None
        First frequency where ``|T|`` falls 3 dB below ``|T(0)|``; inf if never
        (python-control's ``bandwidth``), None when ``T(0)`` is 0 or infinite.
    all_phase_crossings : tuple of Crossing
        Every phase crossover (L real and negative), ascending, with its gain margin.
    all_gain_crossings : tuple of Crossing
        Every gain crossover (|L| = 1), ascending, with its phase margin in degrees.
    notes : tuple of str
        Caveats, in words: infinite margins, searched ranges, conventions.
    closed_loop_stable : bool or None
        Whether ``L/(1 + L)`` is stable; None where that could not be decided.
    """

    gain_margin: float | None
    gain_margin_db: float | None
    phase_crossover_rad_s: float | None
    phase_margin_deg: float
    gain_crossover_rad_s: float | None
    delay_margin_s: float
    sensitivity_peak: float
    sensitivity_peak_rad_s: float
    complementary_peak: float
    bandwidth_rad_s: float | None
    all_phase_crossings: tuple[Crossing, ...]
    all_gain_crossings: tuple[Crossing, ...]
    notes: tuple[str, ...]
    closed_loop_stable: bool | None = None


def frequency_response(loop: Loop, omega: ArrayLike) -> np.ndarray:
    """Complex response L(jω), or L(e^{jω·dt}) for a discrete loop.

    Parameters
    ----------
    loop : Loop
        The loop to evaluate.
    omega : array_like
        Frequencies, rad/s (>= 0; for a discrete loop up to π/dt is meaningful).

    Returns
    -------
    numpy.ndarray
        Complex values, same shape as ``omega``; ``inf`` at an exact pole on the axis.
    """
    w = np.asarray(omega, dtype=float)
    n, d = _num_den(loop, w.ravel())
    out = np.full(n.shape, complex(np.inf, 0.0))
    np.divide(n, d, out=out, where=d != 0)
    return out.reshape(w.shape)


def default_frequency_grid(loop: Loop, n: int = 2000) -> np.ndarray:
    """Log-spaced frequencies (rad/s) spanning the loop's dynamics.

    Parameters
    ----------
    loop : Loop
        The loop the grid is for.
    n : int, default=2000
        Number of log-spaced points.

    Returns
    -------
    numpy.ndarray
        Ascending frequencies, rad/s: ``n`` points from two decades below the
        slowest pole, zero or ``1/delay`` to two decades above the fastest (for a
        discrete loop, up to and including π/dt), plus the natural frequency of
        every mode with damping ratio below 0.05 so resonance peaks are not missed.

    Raises
    ------
    ValueError
        If ``n`` is below 2.
    """
    if n < 2:
        raise ValueError(f"n: expected at least 2 points, got {n!r}")
    lo, hi = _span(loop, decades=2)
    grid = np.geomspace(lo, hi, n)
    resonant = [wn for wn, zeta in _modes(loop) if abs(zeta) < 0.05 and lo < wn < hi]
    return np.unique(np.concatenate([grid, resonant]))


def margins(loop: Loop) -> Margins:
    """Gain, phase and delay margins, Ms, Mt and bandwidth.

    Parameters
    ----------
    loop : Loop
        Open-loop transfer function of the negative-feedback loop.

    Returns
    -------
    Margins
        The margins, every crossing found, and notes on how they were read.

    Notes
    -----
    Phase crossovers are the frequencies ω >= 0 where L is real and negative (ω = 0
    counts when L(0) is finite and negative, ω = π/dt for a discrete loop likewise);
    a phase that only tends to -180° as ω → 0 or ∞ is no crossover, so the gain
    margin is infinite (``math.inf``), never a tiny number. Gain crossovers are where
    |L| = 1. With several crossovers the reported pair follows MATLAB's ``margin``:
    the gain margin closest to 0 dB (smallest ``|log GM|``) and the phase margin
    closest to 0°. The delay margin at a gain crossover ω_c with phase margin PM is
    ``(PM mod 360°)/ω_c`` (PM in rad), the extra dead time that rotates L(jω_c) onto
    -1; the reported value is the smallest over all gain crossovers, or 0 when the
    closed loop is unstable (or, where stability is undecided, when PM <= 0).
    Without dead time stability comes from the closed-loop poles; with dead time on
    a continuous loop, from the argument principle applied to
    ``den(s) + num(s)·exp(-s·delay)``. For a discrete loop the delay margin is a dead
    time in seconds (MATLAB's ``allmargin`` counts sample periods instead).

    References
    ----------
    MathWorks, ``margin`` and ``allmargin`` reference pages (Control System Toolbox).
    K. J. Åström and R. M. Murray, *Feedback Systems*, 2nd ed., 2021, §10.3 (gain,
    phase and stability margins) and §10.4 (time delay).
    """
    notes: list[str] = []
    grid = _search_grid(loop)
    gain_omegas = _gain_crossings(loop, grid, notes)
    real_on_axis = _real_on_axis(loop)
    # Real and positive everywhere (a static gain K > 0): it never reaches −180°.
    positive = real_on_axis and not loop.delay and _positive_on(loop, grid)
    if loop.delay:
        grid, phase_omegas = _delay_search(loop, grid, gain_omegas, notes)
    elif positive:
        phase_omegas = []
    elif real_on_axis:
        phase_omegas = []
        notes.append(
            "L is real at every frequency and negative somewhere: phase crossovers are not "
            "isolated and no gain margin is reported"
        )
    else:
        phase_omegas = _phase_crossings(loop, grid, notes)
    n_gain, d_gain = _num_den(loop, np.asarray(gain_omegas, dtype=float))
    n_phase, d_phase = _num_den(loop, np.asarray(phase_omegas, dtype=float))
    gm_values = np.abs(d_phase) / np.abs(n_phase)
    pm_values = [_phase_margin_deg(a) for a in np.angle(n_gain * np.conj(d_gain))]
    phase_crossings = tuple(
        Crossing(float(w), float(g)) for w, g in zip(phase_omegas, gm_values, strict=True)
    )
    gain_crossings = tuple(
        Crossing(float(w), float(p)) for w, p in zip(gain_omegas, pm_values, strict=True)
    )

    gain_margin: float | None = None
    gain_margin_db: float | None = None
    phase_crossover = None
    if phase_crossings:
        best = min(phase_crossings, key=lambda c: abs(math.log(c.value)))
        gain_margin, phase_crossover = best.value, best.omega
        gain_margin_db = 20.0 * math.log10(best.value)
    elif positive or not real_on_axis:
        gain_margin = gain_margin_db = math.inf
        notes.append(_no_phase_crossover_note(loop, grid))

    phase_margin, gain_crossover = math.inf, None
    if gain_crossings:
        best = min(gain_crossings, key=lambda c: abs(c.value))
        phase_margin, gain_crossover = best.value, best.omega
    else:
        notes.append("no gain crossover (|L| never equals 1): phase margin infinite")

    notes.extend(_conditioning_notes(loop, [phase_crossover, gain_crossover]))
    stable = _closed_loop_stable(loop, grid, gain_omegas, notes)
    delay_margin = _delay_margin(gain_crossings, phase_margin, stable, notes)

    peak_grid = np.unique(np.concatenate([[0.0], grid, gain_omegas]))
    ms, ms_omega = _peak(loop, peak_grid, _sensitivity_abs, notes, "|S|")
    mt, _ = _peak(loop, peak_grid, _complementary_abs, notes, "|T|")
    on_axis = [c.omega for c in gain_crossings if abs(c.value) <= _ON_AXIS_DEG]
    if on_axis:  # L = -1 there: a closed-loop pole on the axis, |S| and |T| unbounded
        ms, ms_omega, mt = math.inf, on_axis[0], math.inf
    bandwidth = _bandwidth(loop, grid, notes)

    return Margins(
        gain_margin=gain_margin,
        gain_margin_db=gain_margin_db,
        phase_crossover_rad_s=phase_crossover,
        phase_margin_deg=phase_margin,
        gain_crossover_rad_s=gain_crossover,
        delay_margin_s=delay_margin,
        sensitivity_peak=ms,
        sensitivity_peak_rad_s=ms_omega,
        complementary_peak=mt,
        bandwidth_rad_s=bandwidth,
        all_phase_crossings=phase_crossings,
        all_gain_crossings=gain_crossings,
        notes=tuple(notes),
        closed_loop_stable=stable,
    )


# ----------------------------------------------------------------------------- helpers


def _coefficients(values: ArrayLike, name: str) -> np.ndarray:
    """Validated read-only 1-D coefficients, leading zeros dropped."""
    array = np.array(values, dtype=float, ndmin=1)  # a copy: the loop owns its coefficients
    if array.ndim != 1 or array.size == 0:
        raise ValueError(f"{name}: expected a 1-D list of coefficients, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name}: expected finite coefficients, got {array.tolist()}")
    if array[0] == 0:  # (a sweep builds thousands of loops: the usual case costs no search)
        nonzero = np.flatnonzero(array)
        array = array[nonzero[0]:] if nonzero.size else np.zeros(1)
    array.setflags(write=False)
    return array


def _nyquist(loop: Loop) -> float:
    """End of the frequency axis: π/dt, or inf if continuous."""
    return math.inf if loop.dt is None else math.pi / loop.dt


def _num_den(loop: Loop, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """num·exp(-jω·delay) and den evaluated on the axis (unit circle)."""
    omega = np.asarray(omega, dtype=float)
    if loop.shifted is not None:
        x = np.where(omega == _nyquist(loop), -2.0 + 0.0j, np.expm1(1j * omega * loop.dt))
        n, d = np.polyval(loop.shifted[0], x), np.polyval(loop.shifted[1], x)
        return (n * np.exp(-1j * omega * loop.delay) if loop.delay else n), d
    if loop.dt is None:
        x = 1j * omega
    else:
        x = np.exp(1j * omega * loop.dt)
        x = np.where(omega == _nyquist(loop), -1.0 + 0.0j, x)  # exactly real at π/dt
    # On the unit circle near z = 1 a sampled loop's poles cluster (e^{p·dt} → 1 as
    # dt → 0) and plain Horner loses digits to cancellation; compensated Horner keeps
    # them. On the imaginary axis plain Horner is accurate.
    evaluate = np.polyval if loop.dt is None else polyval_compensated
    n = evaluate(loop.num, x)
    if loop.delay:
        n = n * np.exp(-1j * omega * loop.delay)
    return n, evaluate(loop.den, x)


def _modes(loop: Loop) -> list[tuple[float, float]]:
    """(natural frequency, damping) of each nonzero pole and zero."""
    roots = np.concatenate([np.roots(loop.num), np.roots(loop.den)])
    if loop.shifted is not None:
        x = np.concatenate([np.roots(loop.shifted[0]), np.roots(loop.shifted[1])])
        roots = np.log1p(x[x != -1].astype(complex)) / loop.dt
    elif loop.dt is not None:
        roots = roots[roots != 0]
        roots = np.log(roots.astype(complex)) / loop.dt
    out = []
    for r in roots:
        wn = abs(r)
        if wn > 0 and math.isfinite(wn):
            out.append((float(wn), float(-r.real / wn)))
    return out


def _span(loop: Loop, decades: int) -> tuple[float, float]:
    """Whole-decade range ``decades`` beyond the outer corners."""
    corners = [wn for wn, _ in _modes(loop)]
    if loop.delay:
        corners.append(1.0 / loop.delay)
    nyq = _nyquist(loop)
    corners = [min(c, nyq) for c in corners]
    if corners:
        lo = 10.0 ** math.floor(math.log10(min(corners)) - decades)
        hi = 10.0 ** math.ceil(math.log10(max(corners)) + decades)
    else:
        lo, hi = 10.0**-decades, 10.0**decades
    if loop.dt is not None:
        hi = nyq
        lo = min(lo, nyq * 10.0**-decades)
    return lo, hi


def _search_grid(loop: Loop) -> np.ndarray:
    """Dense log grid for sign changes, clustered at resonances."""
    lo, hi = _span(loop, decades=_DECADES_BEYOND)
    n_log = max(math.ceil(math.log10(hi / lo) * _POINTS_PER_DECADE), 2)
    parts = [np.geomspace(lo, hi, n_log)]
    offsets = np.linspace(-30.0, 30.0, 241)
    for wn, zeta in _modes(loop):
        if abs(zeta) < _LIGHT_DAMPING:
            parts.append(wn * (1.0 + max(abs(zeta), 1e-9) * offsets))
    grid = np.concatenate(parts)
    nyq = _nyquist(loop)
    grid = grid[(grid > 0) & (grid <= nyq)]
    if loop.dt is not None:
        grid = np.append(grid, nyq)
    return np.unique(grid)


def _delay_search_top(loop: Loop, gain_omegas: Sequence[float]) -> float:
    """Where the dead-time search starts its top: π/dt, or ten times the outermost corner."""
    if loop.dt is not None:
        return _nyquist(loop)
    corners = [wn for wn, _ in _modes(loop)] + [1.0 / loop.delay, *gain_omegas]
    return 10.0 * max(corners)


def _delay_grid(loop: Loop, grid: np.ndarray, top: float) -> tuple[np.ndarray, int]:
    """``grid`` below ``top`` with a linear grid that turns the dead-time phase by at most
    0.05 rad a step (at most 200 000 points), and that grid's point count."""
    count = min(math.ceil(top * loop.delay / _DELAY_PHASE_STEP_RAD), _MAX_LINEAR_POINTS)
    dense = np.unique(np.concatenate([grid[grid < top], np.linspace(0.0, top, count + 1)[1:]]))
    return dense, count


def sensitivity_peak(loop: Loop) -> float:
    """Ms = sup over ω of |S| = |1/(1 + L)| alone, as ``margins`` computes it.

    For searches that need nothing else (the tuner's Ms bound): no crossing is located,
    which with a long dead time is most of the cost of ``margins``.
    """
    ms, _ = _peak(loop, _peak_grid(loop), _sensitivity_abs, [], "|S|")
    return ms


def balanced_sensitivity_peak(loop: Loop) -> tuple[float, float]:
    """sup over ω of |S − T|/2 = |1 − L|/(2·|1 + L|), and where (rad/s; inf as ω → ∞).

    The peak whose inverse is the symmetric disk margin (``disk_margins``), searched
    on ``sensitivity_peak``'s grid and refined the same way; an interior peak's
    frequency is then polished to machine precision (``polish_balanced_peak``).
    """
    value, omega = _peak(loop, _peak_grid(loop), _balanced_abs, [], _BALANCED)
    if not 0.0 < omega < _nyquist(loop):
        return value, omega
    lo, hi = omega * (1.0 - BALANCED_POLISH_SPAN), omega * (1.0 + BALANCED_POLISH_SPAN)
    slope = scalar_function(lambda w: balanced_log_slope(*_num_den_slopes(loop, w)))
    if not slope(lo) > 0.0 > slope(hi):
        return value, omega
    omega = optimize.brentq(slope, lo, hi, xtol=1e-300, rtol=4.0 * np.finfo(float).eps)
    return scalar_function(_balanced_abs(loop))(omega), omega


def balanced_log_slope(n: np.ndarray, d: np.ndarray, dn: np.ndarray, dd: np.ndarray
                       ) -> np.ndarray:
    """d/dω of ln|S − T| = ln|d − n| − ln|d + n| from n, d and their ω-derivatives.

    Its root is where |S − T|/2 peaks: located from a slope, not from values flat to
    rounding there, that frequency is fixed to machine precision whatever the search
    found first (Brent on values pins it to √ε only), so a batched search agrees with
    ``balanced_sensitivity_peak`` to rounding.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        return ((dd - dn) / (d - n) - (dd + dn) / (d + n)).real


def _num_den_slopes(loop: Loop, omega: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``_num_den`` and the ω-derivatives of both (per rad/s), dead time included."""
    omega = np.asarray(omega, dtype=float)
    n, d = _num_den(loop, omega)
    if loop.shifted is not None:
        num, den = loop.shifted
        x = np.expm1(1j * omega * loop.dt)
        dx = 1j * loop.dt * (x + 1.0)
    else:
        num, den = loop.num, loop.den
        x = 1j * omega if loop.dt is None else np.exp(1j * omega * loop.dt)
        dx = np.full_like(x, 1j) if loop.dt is None else 1j * loop.dt * x
    dn = np.polyval(np.polyder(num), x) * dx
    if loop.delay:
        dn = dn * np.exp(-1j * omega * loop.delay) - 1j * loop.delay * n
    return n, d, dn, np.polyval(np.polyder(den), x) * dx


def _peak_grid(loop: Loop) -> np.ndarray:
    """0, the search grid and, with dead time, its linear grid: where peaks are sought."""
    grid = _search_grid(loop)
    if loop.delay:
        grid, _ = _delay_grid(loop, grid, _delay_search_top(loop, ()))
    return np.concatenate([[0.0], grid])


def _delay_search(
    loop: Loop, grid: np.ndarray, gain_omegas: list[float], notes: list[str]
) -> tuple[np.ndarray, list[float]]:
    """Grid resolving the dead-time phase, and its phase crossings.

    A discrete axis is searched up to π/dt. A continuous one is searched from ten
    times its outermost corner upward, doubling, until no crossing beyond can have a
    gain margin nearer 0 dB than the best found (there |L| only decays).
    """
    discrete = loop.dt is not None
    top = _delay_search_top(loop, gain_omegas)
    tail = abs(loop.num[0] / loop.den[0]) if loop.num.size == loop.den.size else 0.0
    while True:
        dense, count = _delay_grid(loop, grid, top)
        found_notes: list[str] = []
        crossings = _phase_crossings(loop, dense, found_notes)
        n, d = _num_den(loop, np.array([*crossings, top]))
        with np.errstate(divide="ignore"):  # a pole on the unit circle at the top: |L| = ∞
            gm = np.abs(d[:-1]) / np.abs(n[:-1])
            best = float(np.min(np.abs(np.log(gm)))) if gm.size else 0.0
            at_top = float(abs(n[-1] / d[-1])) if d[-1] else math.inf
        needed = min(0.1, math.exp(-best))
        if count == _MAX_LINEAR_POINTS:
            reason = "; stopped at the search's size limit"
            break
        if discrete:
            reason = None
            break
        if at_top <= needed:
            reason = ""
            break
        if tail >= needed:
            reason = f"; |L| → {tail:.3g} as ω → ∞, so crossovers continue with GM → {1 / tail:.3g}"
            break
        top *= 2.0
    notes.extend(found_notes)
    if reason is not None:
        notes.append(
            f"dead time keeps turning the phase: phase crossovers searched up to "
            f"{top:.6g} rad/s, where |L| = {at_top:.3g}{reason}"
        )
    return np.unique(np.concatenate([dense, grid])), crossings


def _log_gain(loop: Loop) -> Callable[[np.ndarray], np.ndarray]:
    """ln|L(jω)| as a vectorised function of ω."""

    def f(w: np.ndarray) -> np.ndarray:
        n, d = _num_den(loop, w)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.log(np.abs(n)) - np.log(np.abs(d))

    return f


def _sine_phase(loop: Loop) -> Callable[[np.ndarray], np.ndarray]:
    """sin ∠L(jω) = Im L/|L|, zero where L is real."""

    def f(w: np.ndarray) -> np.ndarray:
        n, d = _num_den(loop, w)
        with np.errstate(divide="ignore", invalid="ignore"):
            return (n * np.conj(d)).imag / (np.abs(n) * np.abs(d))

    return f


def _endpoints(loop: Loop) -> list[float]:
    """Ends of the frequency axis: 0, and π/dt if discrete."""
    return [0.0] if loop.dt is None else [0.0, _nyquist(loop)]


def _gain_crossings(loop: Loop, grid: np.ndarray, notes: list[str]) -> list[float]:
    """Every ω in (0, π/dt) where |L| crosses 1 (delay-free)."""
    f = _log_gain(loop)
    found, flat = refine_roots(
        scalar_function(f),
        polynomial_candidates(loop.num, loop.den, loop.dt, "gain"),
        sign_change_brackets(f(grid), grid),
        _nyquist(loop),
        vectorized=f,
    )
    if flat:
        notes.append(flat_note("|L| = 1", flat))
    return [w for w in found if 0.0 < w < _nyquist(loop)]


def _phase_crossings(loop: Loop, grid: np.ndarray, notes: list[str]) -> list[float]:
    """Every ω >= 0 with L(jω) finite, real and negative."""
    f = _sine_phase(loop)
    guesses = (
        np.zeros(0) if loop.delay else polynomial_candidates(loop.num, loop.den, loop.dt, "phase")
    )
    found, flat = refine_roots(
        scalar_function(f), guesses, sign_change_brackets(f(grid), grid), _nyquist(loop),
        vectorized=f,
    )
    if flat:
        notes.append(flat_note("∠L = -180°", flat))
    found += [w for w in _endpoints(loop) if not _pole_at(loop, w)]
    omega = np.array(merge_near_duplicates(found), dtype=float)
    n, d = _num_den(loop, omega)
    value = n * np.conj(d)
    on_real_axis = np.abs(value.imag) <= RESIDUAL_TOL * np.abs(value)
    return [float(w) for w in omega[(d != 0) & (value.real < 0) & on_real_axis]]


def _pole_at(loop: Loop, omega: float) -> bool:
    """den vanishes at ω to within rounding (as at z = 1)."""
    d = abs(_num_den(loop, np.array([omega]))[1][0])
    if loop.dt is None:
        return d == 0.0
    den = loop.den if loop.shifted is None else loop.shifted[1]
    return d <= _POLE_RTOL * float(np.sum(np.abs(den)))


def _coefficient_sensitivity(loop: Loop, omega: float) -> float:
    """Relative change in L(jω) from one-ulp coefficient changes."""
    n, d = _num_den(loop, np.array([omega]))
    num, den = (loop.num, loop.den) if loop.shifted is None else loop.shifted
    if loop.shifted is not None:
        x = abs(np.expm1(1j * omega * loop.dt))
    else:
        x = abs(1j * omega) if loop.dt is None else 1.0
    eps = np.finfo(float).eps
    bound_n = np.polyval(np.abs(num), x) / abs(n[0]) if n[0] else 0.0
    bound_d = np.polyval(np.abs(den), x) / abs(d[0]) if d[0] else 0.0
    return float(eps * (bound_n + bound_d))


def _conditioning_notes(loop: Loop, omegas: list[float | None]) -> list[str]:
    """Note where the coefficients pin L down to < 9 digits."""
    measured = [(_coefficient_sensitivity(loop, w), w) for w in omegas if w is not None]
    if not measured:
        return []
    sensitivity, omega = max(measured)
    if sensitivity <= _CONDITION_TOL:
        return []
    return [
        f"num/den are ill-conditioned at {omega:.6g} rad/s (poles or zeros cluster, as "
        f"with fast sampling): rounding the coefficients alone moves L by up to "
        f"{sensitivity:.1g} relative there; a factored model would pin it down"
    ]


def _positive_on(loop: Loop, grid: np.ndarray) -> bool:
    """Re L > 0 at every frequency of ``grid`` (and at 0)."""
    n, d = _num_den(loop, np.concatenate([[0.0], grid]))
    return bool(np.all((n * np.conj(d)).real > 0))


def _real_on_axis(loop: Loop) -> bool:
    """L(jω) is real at every frequency (Im L vanishes identically)."""
    if loop.delay:
        return False
    parts, _ = axis_polynomials(loop.num, loop.den, loop.dt)
    rn, i_n, rd, i_d = parts
    odd = imaginary_part_polynomial(parts)
    size_n = np.max(np.abs(np.concatenate([rn, i_n])))
    size_d = np.max(np.abs(np.concatenate([rd, i_d])))
    return bool(np.max(np.abs(odd)) <= 1e-14 * size_n * size_d)


def _phase_margin_deg(angle_rad: float) -> float:
    """180° + ∠L wrapped into (-180, 180], for ∠L in (-π, π]."""
    angle_deg = math.degrees(angle_rad)
    return angle_deg + 180.0 if angle_deg <= 0.0 else angle_deg - 180.0


def _no_phase_crossover_note(loop: Loop, grid: np.ndarray) -> str:
    """Why the gain margin is infinite, with any -180° asymptote."""
    note = "no phase crossover (L never real and negative): gain margin infinite"
    f = _sine_phase(loop)
    ends = np.array([grid[0], grid[-1]])
    n, d = _num_den(loop, ends)
    near = (np.abs(f(ends)) < 1e-2) & ((n * np.conj(d)).real < 0)
    where = [label for label, hit in zip(("0", "∞"), near, strict=True) if hit]
    if where:
        note += f"; the phase only tends to -180° as ω → {' and '.join(where)}"
    return note


def _closed_loop_stable(
    loop: Loop, grid: np.ndarray, gain_omegas: list[float], notes: list[str]
) -> bool | None:
    """Stability of L/(1 + L): poles, or the argument principle."""
    if loop.dt is not None:
        shift = loop.delay / loop.dt
        if abs(shift - round(shift)) > 1e-9 * max(1.0, shift):
            notes.append("closed-loop stability not decided: dead time is not whole samples")
            return None
        if shift >= 1 and round(shift) + loop.den.size - 1 > DENSE_ORDER:
            return _delay_line_stable(loop, round(shift), notes)
        if loop.shifted is not None:
            roots = 1.0 + np.roots(shifted_characteristic(loop, round(shift)))
            return _roots_stable(roots, notes, unit_circle=True)
        den = np.polymul(loop.den, np.r_[1.0, np.zeros(round(shift))])
        return _poles_stable(np.polyadd(den, loop.num), den.size - 1, notes, unit_circle=True)
    if not loop.delay:
        return _poles_stable(np.polyadd(loop.den, loop.num), loop.den.size - 1, notes)
    return _argument_principle(loop, grid, gain_omegas, notes)


def shifted_characteristic(loop: Loop, delay_steps: int) -> np.ndarray:
    """den(x)·(1 + x)^N + num(x) in x = z − 1: its roots plus 1 are the closed-loop poles."""
    num, den = loop.shifted
    if delay_steps:
        den = np.polymul(den, (np.poly1d([1.0, 1.0]) ** delay_steps).coeffs)
    return np.polyadd(den, num)


def _poles_stable(q: np.ndarray, degree: int, notes: list[str], unit_circle: bool = False) -> bool:
    """All roots of the characteristic polynomial q strictly stable."""
    q = np.trim_zeros(np.asarray(q, dtype=float), "f")
    if q.size - 1 < degree:
        notes.append("1 + L vanishes at infinity: the closed loop is not proper")
        return False
    return _roots_stable(np.roots(q), notes, unit_circle)


def _roots_stable(roots: np.ndarray, notes: list[str], unit_circle: bool) -> bool:
    """Every closed-loop pole strictly inside the unit circle (left half-plane)."""
    margin = 1e-12 * np.maximum(1.0, np.abs(roots))
    stable = (
        bool(np.all(np.abs(roots) < 1.0 - 1e-12))
        if unit_circle
        else bool(np.all(roots.real < -margin))
    )
    if not stable:
        notes.append(_UNSTABLE_NOTE)
    return stable


def _delay_line_stable(loop: Loop, shift: int, notes: list[str]) -> bool:
    """All zeros of den(z)·z^shift + num(z) inside the unit circle, without forming it."""
    degree = shift + loop.den.size - 1
    stable = characteristic_zero_count(loop.den, loop.num, shift, 1.0 - 1e-12) == degree
    if not stable:
        notes.append(_UNSTABLE_NOTE)
    return stable


def _argument_principle(
    loop: Loop, grid: np.ndarray, gain_omegas: list[float], notes: list[str]
) -> bool | None:
    """Count RHP zeros of den(s) + num(s)·exp(-s·delay)."""
    degree = loop.den.size - 1
    if loop.num.size > loop.den.size or (
        loop.num.size == loop.den.size and abs(loop.num[0]) >= abs(loop.den[0])
    ):
        notes.append("closed-loop stability not decided: dead time with |L(∞)| >= 1")
        return None
    roots_d = np.roots(loop.den)
    scale = max([1.0, 1.0 / loop.delay, *np.abs(np.roots(loop.num)), *np.abs(roots_d)])
    top = 10.0 * max(scale, *gain_omegas, 0.0)
    if top > grid[-1]:
        notes.append("closed-loop stability not decided: frequency range too wide")
        return None
    omega = np.concatenate([[0.0], grid[grid < top], [top]])
    for _ in range(30):
        n, d = _num_den(loop, omega)
        q = d + n
        if np.any(np.abs(q) <= 1e-12 * (np.abs(d) + np.abs(n))):
            notes.append("closed loop has a pole on the imaginary axis")
            return False
        steps = np.abs(np.diff(np.unwrap(np.angle(q))))
        coarse = np.flatnonzero(steps > math.pi / 4)
        if coarse.size == 0:
            break
        omega = np.sort(np.concatenate([omega, 0.5 * (omega[coarse] + omega[coarse + 1])]))
    else:
        notes.append("closed-loop stability not decided: phase of 1 + L not resolved")
        return None
    turn = float(np.unwrap(np.angle(q))[-1] - np.angle(q[0]))
    turn += float(np.sum(math.pi / 2 - np.arctan2(top - roots_d.imag, -roots_d.real)))
    turn -= float(np.angle(1.0 + n[-1] / d[-1]))
    unstable_zeros = degree / 2.0 - turn / math.pi
    count = round(unstable_zeros)
    if abs(unstable_zeros - count) > 0.25:
        notes.append("closed-loop stability not decided: winding number not an integer")
        return None
    if count > 0:
        notes.append(
            f"closed loop unstable ({count} right-half-plane poles): margins measure "
            "distance to the boundary only"
        )
    return count == 0


def _delay_margin(
    gain_crossings: tuple[Crossing, ...],
    phase_margin: float,
    stable: bool | None,
    notes: list[str],
) -> float:
    """Least extra dead time reaching -1; 0 if already unstable, inf without crossover."""
    if not gain_crossings:
        return math.inf
    if stable is False:
        notes.append("delay margin 0: the closed loop is already unstable")
        return 0.0
    if stable is None and phase_margin <= 0.0:
        notes.append("delay margin 0: phase margin <= 0 with stability undecided, read as unstable")
        return 0.0
    return min(math.radians(c.value % 360.0) / c.omega for c in gain_crossings)


def _sensitivity_abs(loop: Loop) -> Callable[[np.ndarray], np.ndarray]:
    """|S(jω)| = |den|/|den + num·e^{-jωτ}|, finite at poles of L."""

    def f(w: np.ndarray) -> np.ndarray:
        n, d = _num_den(loop, w)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.abs(d) / np.abs(d + n)

    return f


def _balanced_abs(loop: Loop) -> Callable[[np.ndarray], np.ndarray]:
    """|S − T|/2 (jω) = |den − num·e^{-jωτ}|/(2·|den + num·e^{-jωτ}|)."""

    def f(w: np.ndarray) -> np.ndarray:
        n, d = _num_den(loop, w)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.abs(d - n) / (2.0 * np.abs(d + n))

    return f


def _complementary_abs(loop: Loop) -> Callable[[np.ndarray], np.ndarray]:
    """|T(jω)| = |num|/|den + num·e^{-jωτ}|."""

    def f(w: np.ndarray) -> np.ndarray:
        n, d = _num_den(loop, w)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.abs(n) / np.abs(d + n)

    return f


def _peak(
    loop: Loop,
    grid: np.ndarray,
    make: Callable[[Loop], Callable[[np.ndarray], np.ndarray]],
    notes: list[str],
    label: str,
) -> tuple[float, float]:
    """Supremum of a magnitude over ω: grid maxima, then Brent."""
    f = make(loop)
    values = f(grid)
    values = np.where(np.isnan(values), 0.0, values)
    if np.any(np.isinf(values)):
        i = int(np.flatnonzero(np.isinf(values))[0])
        return math.inf, float(grid[i])
    padded = np.concatenate([[-np.inf], values, [-np.inf]])
    local = np.flatnonzero((padded[1:-1] >= padded[:-2]) & (padded[1:-1] >= padded[2:]))
    local = local[np.argsort(values[local])[::-1][:_PEAKS_REFINED]]
    best_value, best_omega = -math.inf, math.nan
    g = scalar_function(f)
    for i in local:
        value, omega = float(values[i]), float(grid[i])
        if 0 < i < grid.size - 1:
            a, b = float(grid[i - 1]), float(grid[i + 1])
            result = optimize.minimize_scalar(
                lambda w: -g(w), bounds=(a, b), method="bounded", options={"xatol": 1e-13 * b}
            )
            if -result.fun > value:
                value, omega = float(-result.fun), float(result.x)
        if value > best_value:
            best_value, best_omega = value, omega
    tail = _peak_tail(loop, label)
    rising_to_end = best_omega == grid[-1] and tail >= best_value * (1.0 - 1e-6)
    if tail > best_value * (1.0 + 1e-12) or rising_to_end:
        notes.append(f"sup {label} is approached as ω → ∞")
        best_value, best_omega = tail, math.inf
    return best_value, best_omega


def _peak_tail(loop: Loop, label: str) -> float:
    """lim sup of |S|, |T| or |S − T|/2 as ω → ∞ (0 for a discrete loop)."""
    if loop.dt is not None:
        return 0.0  # the axis ends at π/dt, a grid point
    if loop.num.size > loop.den.size:  # improper: |S| → 0, |T| → 1 on the grid, |S − T|/2 → ½
        return 0.5 if label == _BALANCED else 0.0
    if loop.num.size < loop.den.size:
        return {"|S|": 1.0, _BALANCED: 0.5}.get(label, 0.0)
    n_inf, d_inf = abs(loop.num[0]), abs(loop.den[0])
    top = {"|S|": d_inf, _BALANCED: 0.5 * abs(loop.den[0] - loop.num[0])}.get(label, n_inf)
    if loop.delay and label == _BALANCED:  # worst phase: (|d| + |n|)/(2·||d| − |n||)
        top = 0.5 * (d_inf + n_inf)
    # With dead time the phase sweeps round at high frequency: the worst case is |d| - |n|.
    bottom = abs(d_inf - n_inf) if loop.delay else abs(loop.den[0] + loop.num[0])
    return top / bottom if bottom else math.inf


def _bandwidth(loop: Loop, grid: np.ndarray, notes: list[str]) -> float | None:
    """First ω where |T| falls to |T(0)|/√2, to machine precision."""
    n0, d0 = (float(v[0].real) for v in _num_den(loop, np.array([0.0])))
    if d0 + n0 == 0.0 or n0 == 0.0:
        notes.append("bandwidth undefined: closed-loop gain at ω = 0 is infinite or zero")
        return None
    target = abs(n0 / (d0 + n0)) / math.sqrt(2.0)
    t_abs = _complementary_abs(loop)

    def f(w: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return np.log(t_abs(w)) - math.log(target)

    guesses = []
    if not loop.delay:
        guesses = polynomial_candidates(
            loop.num, loop.den, loop.dt, "bandwidth", target * math.sqrt(2.0)
        )
    g = scalar_function(f)
    roots, _ = refine_roots(g, guesses, sign_change_brackets(f(grid), grid), _nyquist(loop))
    for w in roots:
        h = SLOPE_STEP * w
        if g(w - h) > 0.0 > g(min(w + h, _nyquist(loop))):
            return w
    notes.append("bandwidth infinite: |T| never falls 3 dB below |T(0)|")
    return math.inf
