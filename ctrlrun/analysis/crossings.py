"""Crossing frequencies: polynomial candidates, Brent refinement.

A crossing is a root in ω of a real function of the response (ln|L|, sin ∠L, ...).
Candidates come two ways: as real roots of polynomials in ν wherever the condition
is rational — ν = ω for a continuous loop, ν = tan(ω·dt/2) for a discrete one, in
the w-plane ``z = (1 + w)/(1 - w)``, ``w = jν`` — and as sign changes between
neighbouring grid points. :func:`refine_roots` polishes both with Brent's method on
the exact function and sets apart the roots where it only touches zero.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction

import numpy as np
from numpy.polynomial import polynomial as npp
from numpy.typing import ArrayLike
from scipy import optimize

__all__ = [
    "RESIDUAL_TOL",
    "SLOPE_STEP",
    "axis_polynomials",
    "flat_note",
    "imaginary_part_polynomial",
    "merge_near_duplicates",
    "polynomial_candidates",
    "refine_brackets",
    "refine_roots",
    "scalar_function",
    "sign_change_brackets",
]

# A polynomial root x = ω² counts as real when |Im x| <= this · |x| (then verified).
_ROOT_IMAG_RTOL = 1e-6
# A refined crossing is accepted when the residual of its defining function is below this.
RESIDUAL_TOL = 1e-9
# A crossing must change its defining function by this much per e-fold of ω (a touch
# without crossing, or rounding noise on a flat response, is no crossover).
_MIN_SLOPE = 1e-5
SLOPE_STEP = 1e-4
# Two crossings closer than this (relative) are the same crossing.
_SAME_CROSSING_RTOL = 1e-9
# A sign change between two grid values both smaller than this is rounding noise.
_NOISE_FLOOR = 1e-12
# Past this many sign-change brackets they are refined together, on arrays.
_MANY_BRACKETS = 32
_MAX_REFINE_STEPS = 80


def axis_polynomials(
    num: np.ndarray, den: np.ndarray, dt: float | None
) -> tuple[tuple[np.ndarray, ...], Callable]:
    """Split num and den on the axis into real polynomials in ν.

    Parameters
    ----------
    num, den : numpy.ndarray
        Loop numerator and denominator, highest power first.
    dt : float or None
        None for a continuous loop; else the sample time, s.

    Returns
    -------
    parts : tuple of numpy.ndarray
        ``(Rn, In, Rd, Id)``: Re and Im of num and den on the axis as ascending
        real polynomials in ν.
    to_omega : callable
        The map from ν to ω, rad/s.

    Notes
    -----
    ν = ω for a continuous loop, ν = tan(ω·dt/2) (the w-plane) for a discrete one.
    """
    if dt is None:
        to_omega = np.asarray
    else:
        degree = den.size - 1
        num, den = _w_plane(num, degree), _w_plane(den, degree)

        def to_omega(nu: np.ndarray) -> np.ndarray:
            """ω from the w-plane frequency ν = tan(ω·dt/2)."""
            return 2.0 * np.arctan(nu) / dt

    return (*_axis_parts(num), *_axis_parts(den)), to_omega


def imaginary_part_polynomial(parts: tuple[np.ndarray, ...]) -> np.ndarray:
    """Im(num·conj(den)) on the axis as a polynomial in ν.

    Parameters
    ----------
    parts : tuple of numpy.ndarray
        ``(Rn, In, Rd, Id)`` from :func:`axis_polynomials`.

    Returns
    -------
    numpy.ndarray
        Ascending coefficients of ``In·Rd - Rn·Id``; it vanishes where L is real.
    """
    rn, i_n, rd, i_d = parts
    return npp.polysub(npp.polymul(i_n, rd), npp.polymul(rn, i_d))


def polynomial_candidates(
    num: np.ndarray, den: np.ndarray, dt: float | None, kind: str, target: float = 0.0
) -> np.ndarray:
    """Approximate crossing frequencies from polynomial roots.

    Parameters
    ----------
    num, den : numpy.ndarray
        Loop numerator and denominator, highest power first (dead time left out).
    dt : float or None
        None for a continuous loop; else the sample time, s.
    kind : {"gain", "phase", "bandwidth"}
        |L| = 1; L real; or ``2·|num|² = target²·|num + den|²``.
    target : float, default=0.0
        |T(0)| for ``kind="bandwidth"``; unused otherwise.

    Returns
    -------
    numpy.ndarray
        Frequencies > 0, rad/s, good to polynomial-root accuracy: guesses for
        :func:`refine_roots`.
    """
    parts, to_omega = axis_polynomials(num, den, dt)
    rn, i_n, rd, i_d = parts
    if kind == "gain":
        q = npp.polysub(
            npp.polyadd(npp.polymul(rn, rn), npp.polymul(i_n, i_n)),
            npp.polyadd(npp.polymul(rd, rd), npp.polymul(i_d, i_d)),
        )
    elif kind == "phase":
        odd = imaginary_part_polynomial(parts)
        q = odd[1:] if odd.size > 1 else np.zeros(1)
    else:  # bandwidth: 2|N|² = |T(0)|²·|N + D|²
        rs, i_s = npp.polyadd(rn, rd), npp.polyadd(i_n, i_d)
        q = npp.polysub(
            2.0 * npp.polyadd(npp.polymul(rn, rn), npp.polymul(i_n, i_n)),
            target**2 * npp.polyadd(npp.polymul(rs, rs), npp.polymul(i_s, i_s)),
        )
    return np.asarray(to_omega(_positive_roots_in_square(q)), dtype=float)


def scalar_function(function: Callable[[np.ndarray], np.ndarray]) -> Callable[[float], float]:
    """Turn a vectorised function of ω into one of a float.

    Parameters
    ----------
    function : callable
        Maps an array of frequencies (rad/s) to an array of values.

    Returns
    -------
    callable
        ``w -> float(function([w])[0])``.
    """
    return lambda w: float(function(np.array([w]))[0])


def sign_change_brackets(values: np.ndarray, grid: np.ndarray) -> list[tuple[float, float]]:
    """Find neighbouring grid points where values change sign.

    Parameters
    ----------
    values : numpy.ndarray
        A function sampled on ``grid``.
    grid : numpy.ndarray
        Ascending frequencies, rad/s.

    Returns
    -------
    list of (float, float)
        Brackets ``(grid[i], grid[i + 1])`` with finite values of opposite sign,
        not both below the rounding-noise floor.
    """
    finite = np.isfinite(values)
    a, b = values[:-1], values[1:]
    change = finite[:-1] & finite[1:] & (np.sign(a) * np.sign(b) < 0)
    change &= np.maximum(np.abs(a), np.abs(b)) > _NOISE_FLOOR
    return [(float(grid[i]), float(grid[i + 1])) for i in np.flatnonzero(change)]


def refine_roots(
    function: Callable[[float], float],
    guesses: ArrayLike,
    brackets: list[tuple[float, float]],
    upper: float,
    vectorized: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[list[float], list[float]]:
    """Refine roots of a function to machine precision.

    Parameters
    ----------
    function : callable
        A real function of one frequency, rad/s.
    guesses : array_like
        Approximate roots, rad/s; each is bracketed in a widening window first.
    brackets : list of (float, float)
        Intervals over which ``function`` changes sign.
    upper : float
        The end of the frequency axis, rad/s (``inf`` if continuous).
    vectorized : callable, optional
        The same function of an array of frequencies. With more than
        ``_MANY_BRACKETS`` brackets (a long dead time turns the phase hundreds of
        times) they are refined together on arrays (Illinois) instead of one Brent
        solve each: the same precision at a fraction of the Python calls.

    Returns
    -------
    crossings : list of float
        Distinct roots, ascending, where ``function`` changes sign.
    flat : list of float
        Roots where it only touches zero or is flat to rounding.
    """
    if vectorized is not None and len(brackets) > _MANY_BRACKETS:
        found: list[float | None] = list(_refine_all(vectorized, brackets))
    else:
        found = [_brent(function, a, b) for a, b in brackets]
    for guess in np.asarray(guesses, dtype=float):
        if not 0.0 < guess <= upper:
            continue
        for delta in (1e-10, 1e-8, 1e-6, 1e-4, 1e-3):
            a, b = guess * (1.0 - delta), min(guess * (1.0 + delta), upper)
            fa, fb = function(a), function(b)
            if math.isfinite(fa) and math.isfinite(fb) and fa * fb <= 0.0:
                found.append(_brent(function, a, b))
                break
    if vectorized is None:
        def vectorized(w: np.ndarray) -> np.ndarray:
            return np.array([function(float(x)) for x in w])
    candidates = [w for w in found if w is not None]
    roots = merge_near_duplicates(_small_residuals(vectorized, candidates))
    return _split_flat(vectorized, roots, upper)


def merge_near_duplicates(values: list[float]) -> list[float]:
    """Sort values, merging near-duplicates.

    Parameters
    ----------
    values : list of float
        Frequencies, rad/s, in any order.

    Returns
    -------
    list of float
        Ascending; a value within a relative 1e-9 of the one kept before it is
        dropped.
    """
    out: list[float] = []
    for w in sorted(values):
        if out and abs(w - out[-1]) <= _SAME_CROSSING_RTOL * max(abs(w), abs(out[-1])):
            continue
        out.append(w)
    return out


def flat_note(kind: str, flat: list[float]) -> str:
    """Say why flat near-roots were not counted as crossings.

    Parameters
    ----------
    kind : str
        The condition, e.g. ``"|L| = 1"``.
    flat : list of float
        The flat roots from :func:`refine_roots`, rad/s.

    Returns
    -------
    str
        A note naming up to three of them.
    """
    where = ", ".join(f"{w:.6g}" for w in flat[:3])
    return (
        f"{kind} near {where} rad/s not counted as a crossover: the response only touches "
        f"it there, or is flat to rounding (changes by < {_MIN_SLOPE:g} per e-fold of ω)"
    )


# ----------------------------------------------------------------------------- helpers


def _axis_parts(coefficients: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Re and Im of p(jν) as ascending real polynomials in ν."""
    ascending = np.asarray(coefficients, dtype=float)[::-1]
    unit = np.array([1.0, 1.0j, -1.0, -1.0j])[np.arange(ascending.size) % 4]
    values = ascending * unit
    return values.real.copy(), values.imag.copy()


def _w_plane(coefficients: np.ndarray, degree: int) -> np.ndarray:
    """Coefficients of (1 - w)^degree · p((1 + w)/(1 - w)) in w.

    Highest power first, computed in exact rational arithmetic and rounded once: the
    sums cancel heavily when the poles cluster near z = 1 (fast sampling).
    """
    out = [Fraction(0)] * (degree + 1)
    for k, a in enumerate(np.asarray(coefficients, dtype=float)[::-1]):
        term = [Fraction(int(c)) for c in _binomial_product(k, degree - k)]
        for i, c in enumerate(term):
            out[i] += Fraction(float(a)) * c
    return np.array([float(c) for c in out])[::-1]


def _binomial_product(plus: int, minus: int) -> list[int]:
    """Ascending integer coefficients of (1 + w)^plus · (1 - w)^minus."""
    out = [1]
    for sign in [1] * plus + [-1] * minus:
        out = [a + sign * b for a, b in zip([*out, 0], [0, *out], strict=True)]
    return out


def _positive_roots_in_square(even: np.ndarray) -> np.ndarray:
    """Positive ν with q(ν²) = 0 (q given by ascending coefficients)."""
    in_x = np.asarray(even, dtype=float)[::2]
    scale = np.max(np.abs(in_x), initial=0.0)
    if scale == 0.0:
        return np.zeros(0)
    x = np.roots(np.trim_zeros(in_x / scale, "b")[::-1])
    x = x[(x.real > 0) & (np.abs(x.imag) <= _ROOT_IMAG_RTOL * np.abs(x))]
    return np.sqrt(x.real)


def _refine_all(function: Callable[[np.ndarray], np.ndarray],
                brackets: list[tuple[float, float]]) -> np.ndarray:
    """Refine every bracket at once to Brent's tolerance; NaN where a pole sits inside."""
    a, b = (np.array(side, dtype=float) for side in zip(*brackets, strict=True))
    return refine_brackets(function, a, b)


def refine_brackets(function: Callable[[np.ndarray], np.ndarray], a: np.ndarray,
                    b: np.ndarray) -> np.ndarray:
    """The root of ``function`` in each bracket [a, b] (a sign change, 0 < a < b) to
    1e-15 relative, all at once; NaN where a pole sits inside.

    ``function`` maps an array of frequencies (the i-th for bracket i) to values. The
    Illinois variant of regula falsi (superlinear, never leaves its bracket), with a
    bisection step wherever the secant point would not shrink the bracket.
    """
    fa, fb = function(a), function(b)
    valid = np.isfinite(fa) & np.isfinite(fb)
    side = np.zeros(a.shape, dtype=int)  # which end was kept last: -1 a, +1 b
    for _ in range(_MAX_REFINE_STEPS):
        active = valid & (b - a > 1e-15 * b) & (fa != 0) & (fb != 0)
        if not np.any(active):
            break
        with np.errstate(invalid="ignore", divide="ignore"):
            x = b - fb * (b - a) / (fb - fa)
        inside = np.isfinite(x) & (x > a) & (x < b)
        x = np.where(inside, x, 0.5 * (a + b))
        fx = np.where(active, function(np.where(active, x, a)), fa)
        valid &= ~np.isnan(fx)
        left = active & (np.sign(fx) == np.sign(fa))  # root in [x, b]
        right = active & ~left
        fb = np.where(left & (side == 1), 0.5 * fb, fb)  # Illinois: halve the kept end
        fa = np.where(right & (side == -1), 0.5 * fa, fa)
        a, fa = np.where(left, x, a), np.where(left, fx, fa)
        b, fb = np.where(right, x, b), np.where(right, fx, fb)
        side = np.where(left, 1, np.where(right, -1, side))
    root = np.where(fa == 0, a, np.where(fb == 0, b, 0.5 * (a + b)))
    return np.where(valid, root, np.nan)


def _small_residuals(function: Callable[[np.ndarray], np.ndarray],
                     candidates: list[float]) -> list[float]:
    """The candidates where |function| is below RESIDUAL_TOL (NaN ones dropped)."""
    omega = np.array([w for w in candidates if math.isfinite(w)], dtype=float)
    if omega.size == 0:
        return []
    return [float(w) for w in omega[np.abs(function(omega)) < RESIDUAL_TOL]]


def _split_flat(function: Callable[[np.ndarray], np.ndarray], roots: list[float],
                upper: float) -> tuple[list[float], list[float]]:
    """(true crossings, flat roots): a crossing has a slope of at least ``_MIN_SLOPE``."""
    omega = np.array(roots, dtype=float)
    if omega.size == 0:
        return [], []
    a, b = omega * math.exp(-SLOPE_STEP), np.minimum(omega * math.exp(SLOPE_STEP), upper)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (function(b) - function(a)) / np.log(b / a)
    crossing = np.isfinite(slope) & (np.abs(slope) >= _MIN_SLOPE)
    return [float(w) for w in omega[crossing]], [float(w) for w in omega[~crossing]]


def _brent(function: Callable[[float], float], a: float, b: float) -> float | None:
    """Brent's method to machine precision; None at a pole (NaN)."""
    try:
        root = optimize.brentq(function, a, b, xtol=1e-15 * b, rtol=4 * np.finfo(float).eps)
    except ValueError:  # brentq refuses a NaN value: the bracket holds an exact pole or zero
        return None
    return float(root)
