"""The sampled loops of many variants at once: their stability and loop models.

``closed_loop_stability`` and ``sampled_loop_model`` of one variant cancel common
pole-zero pairs (np.roots of the plant's num and den), realise the rest in companion
form, sample it (exact ZOH), form the closed-loop matrix and its eigenvalues and the
sampled plant's transfer functions (in z and in x = z − 1). Here every step is taken on
stacks of variants of one structure (state count, controller order, dead time in
whole periods, feedthrough), with the same arithmetic: LAPACK per matrix in ``eigvals``
and ``expm``, and np.poly's convolutions written out over the variant axis (its complex
products as np.convolve's BLAS dot forms them, real and imaginary sums apart), so each
variant gets the values its own call gives.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ctrlrun.analysis.delay_line import DENSE_ORDER
from ctrlrun.analysis.frequency import Loop
from ctrlrun.analysis.loop import LoopModel, with_formed_loop
from ctrlrun.analysis.periodic import is_periodic
from ctrlrun.analysis.sampled_loop import CANCEL_TOL, law_transfer_function
from ctrlrun.analysis.stability import (
    STABLE_TOL,
    ClosedLoopStability,
    closed_loop_blocks,
    model_description,
)
from ctrlrun.controllers import Controller
from ctrlrun.plants.discretize import augmented_matrices, split_delay, zoh_many
from ctrlrun.plants.linear import LinearPlant, companion_arrays, feedthrough_numerator

__all__ = ["batched_sampled_loops"]

_TINY = 1e-290
# np.convolve's BLAS dot sums a product of factors both this long or longer in blocks;
# a shorter factor's sums it takes in order, as ``convolve_many`` does.
_IN_ORDER_TERMS = 16
_LoopResult = tuple[ClosedLoopStability, LoopModel]


def batched_sampled_loops(plants: Sequence[LinearPlant], controllers: Sequence[Controller]
                          ) -> list[_LoopResult | None]:
    """``(closed_loop_stability(p, c), sampled_loop_model(p, c))`` of each variant.

    Covered: a SISO plant (continuous, or discrete at the controller's period), its dead
    time a whole number of periods, under a law that does not read the state and is not
    multi-rate, the loop well posed (``check_well_posed`` passes; a sampled plant is
    strictly proper, so it always is). None for any other variant (a fractional dead
    time among them), and for one where either function would raise or a pole and zero
    nearly cancel: the caller runs the per-variant functions for it (and gets their
    error).
    """
    result: list[_LoopResult | None] = [None] * len(plants)
    groups: dict[tuple[int, int, bool, int], list[int]] = {}
    laws = {}
    known: dict[int, tuple[np.ndarray, ...] | None] = {}  # a sweep shares controllers
    for i, (plant, controller) in enumerate(zip(plants, controllers, strict=True)):
        covered = _covered_law(plant, controller, known)
        if covered is not None:
            laws[i], steps = covered
            groups.setdefault((plant.n_states, laws[i][0].shape[0], plant.dt is not None,
                               steps), []).append(i)
    for (_, _, discrete, steps), members in groups.items():
        index = np.array(members)
        loops = _group(index, plants, controllers, laws, (discrete, steps))
        for i, pair in zip(members, loops, strict=True):
            result[i] = pair
    return result


def _linear_law(controller: Controller) -> tuple[np.ndarray, ...] | None:
    """The controller's (Ac, Bc, Cc, Dc) from y to u if the batch covers the law (one
    input, one output, single-rate, not reading the state), else None."""
    if controller.measures_state or is_periodic(controller):
        return None
    try:
        law = controller.feedback_state_space()
    except (AttributeError, TypeError):  # a law without a linear part: run's error
        return None
    return law if law[1].shape[1] == 1 and law[2].shape[0] == 1 else None


def _covered_law(plant: LinearPlant, controller: Controller,
                 known: dict[int, tuple[np.ndarray, ...] | None]
                 ) -> tuple[tuple[np.ndarray, ...], int] | None:
    """The controller's (Ac, Bc, Cc, Dc) and the dead time in whole periods if the batch
    covers the variant, else None; ``known`` holds ``_linear_law`` by controller id."""
    if (plant.n_inputs != 1 or plant.n_outputs != 1 or plant.n_states == 0
            or not (math.isfinite(plant.delay) and plant.delay >= 0)):
        return None
    h = controller.sample_time
    if plant.dt is not None:
        if not math.isclose(h, plant.dt, rel_tol=1e-9):
            return None  # discretize raises for it
        steps = round(plant.delay / plant.dt)
    else:
        steps, fraction = split_delay(plant.delay, h)
        if fraction > 0:
            return None
    if id(controller) not in known:
        known[id(controller)] = _linear_law(controller)
    law = known[id(controller)]
    if law is None or plant.n_states + steps + 1 + law[0].shape[0] > DENSE_ORDER:
        return None
    return law, steps


def _group(index: np.ndarray, plants: Sequence[LinearPlant],
           controllers: Sequence[Controller], laws: dict[int, tuple[np.ndarray, ...]],
           kind: tuple[bool, int]) -> list[_LoopResult | None]:
    """The variants ``index`` of one structure: plants of one state count, discrete or
    not, of one dead time (whole periods), laws of one order (``kind``: discrete, steps)."""
    discrete = kind[0]
    A = np.stack([plants[i].A for i in index])
    B = np.stack([plants[i].B for i in index])
    C = np.stack([plants[i].C for i in index])
    D = np.stack([plants[i].D for i in index])
    h = np.array([controllers[i].sample_time for i in index], float)
    out: list[_LoopResult | None] = [None] * index.size
    finite = np.all(np.isfinite(A), axis=(1, 2)) & np.all(np.isfinite(B), axis=(1, 2))
    finite &= np.all(np.isfinite(C), axis=(1, 2)) & np.all(np.isfinite(D), axis=(1, 2))
    keep = np.flatnonzero(finite)
    if discrete:  # minimal_plant cancels a discrete plant in x = z − 1
        A = A - np.eye(A.shape[-1])
    num, den, real = _transfer_functions(A[keep], B[keep], C[keep], D[keep, 0, 0])
    lead = _leading_zeros(num)
    ok = real & (lead < num.shape[1])
    keys = np.stack([lead, _trailing_zeros(num), _trailing_zeros(den)], axis=1)
    for key in _unique_rows(keys[ok]):
        rows = np.flatnonzero(ok & np.all(keys == key, axis=1))
        for j, pair in zip(keep[rows], _minimal_group(
                num[rows, key[0]:], key[1], den[rows], key[2], index[keep[rows]], h[keep[rows]],
                controllers, laws, kind), strict=True):
            out[j] = pair
    return out


def _minimal_group(num: np.ndarray, num_trailing: int, den: np.ndarray, den_trailing: int,
                   index: np.ndarray, h: np.ndarray, controllers: Sequence[Controller],
                   laws: dict[int, tuple[np.ndarray, ...]], kind: tuple[bool, int]
                   ) -> list[_LoopResult | None]:
    """``minimal_plant``'s companion realisation of plants of one zero and pole pattern
    (num without leading zeros), then their loops; None where a pair nearly cancels."""
    out: list[_LoopResult | None] = [None] * index.size
    (zeros, zeros_ok), (poles, poles_ok) = (roots_many(num, num_trailing),
                                            roots_many(den, den_trailing))
    distance = np.abs(zeros[:, :, None] - poles[:, None, :])
    near = distance <= 2 * CANCEL_TOL * np.maximum(1.0, np.abs(zeros))[:, :, None]
    gain = num[:, 0] / den[:, 0]
    ok = ~np.any(near, axis=(1, 2)) & (gain != 0) & np.isfinite(gain) & zeros_ok & poles_ok
    new_num = gain[:, None] * poly_many(zeros)[0].real  # [gain] without zeros
    new_den = poly_many(poles)[0].real
    Am, Bm, Cm, Dm = companion_arrays(new_num, new_den)
    if kind[0]:
        Am = Am + np.eye(Am.shape[-1])
    ok &= np.all(np.isfinite(Am), axis=(1, 2)) & np.all(np.isfinite(Cm), axis=(1, 2))
    ok &= np.isfinite(Dm[:, 0, 0])
    biproper = Dm[:, 0, 0] != 0
    for flag in (False, True):
        rows = np.flatnonzero(ok & (biproper == flag))
        if rows.size:
            loops = _loops(Am[rows], Bm[rows], Cm[rows], Dm[rows] if flag else None,
                           index[rows], h[rows], controllers, laws, kind)
            for j, pair in zip(rows, loops, strict=True):
                out[j] = pair
    return out


def _loops(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | None,
           index: np.ndarray, h: np.ndarray, controllers: Sequence[Controller],
           laws: dict[int, tuple[np.ndarray, ...]], kind: tuple[bool, int]
           ) -> list[_LoopResult | None]:
    """The sampled loops of minimal plants (A, B, C, D) stacked: ``discretize``, the
    closed-loop matrix and its eigenvalues, the plant's sampled transfer functions."""
    out: list[_LoopResult | None] = [None] * index.size
    discrete, steps = kind
    if discrete:
        Phi, Gamma0, finite = A, B, np.ones(index.size, bool)
    else:
        Phi, Gamma0, finite = zoh_many(A, B, h)
    Ap, Bp, Cp = augmented_matrices(Phi, Gamma0, None, C, D, steps)
    distinct, position = _distinct_laws([laws[i] for i in index])
    Ac, Bc, Cc, Dc = (np.stack([law[k] for law in distinct])[position] for k in range(4))
    with np.errstate(invalid="ignore", over="ignore"):  # the rows out of range are dropped
        matrix = closed_loop_blocks(Ap, Bp, Cp, Ac, Bc, Cc, Dc)
    rows = np.flatnonzero(finite & np.all(np.isfinite(matrix), axis=(1, 2)))
    if not rows.size:
        return out
    # The sampled plant as transfer_function reads it, its N whole periods left out:
    # (Φ, Γ0, C) or, with a feedthrough, the register of u[k−1] included.
    if D is None:
        A_tf, B_tf, C_tf = Phi[rows], Gamma0[rows], C[rows]
    else:
        A_tf, B_tf, C_tf = augmented_matrices(Phi[rows], Gamma0[rows], None, C[rows],
                                              D[rows], 0)
    zero = np.zeros(rows.size)
    plain = _transfer_functions(A_tf, B_tf, C_tf, zero)
    shifted = _transfer_functions(A_tf - np.eye(A_tf.shape[-1]), B_tf, C_tf, zero)
    valid = plain[2] & shifted[2]
    law_tfs = _law_tfs(distinct, position[rows])
    plant_lead = np.minimum(_leading_zeros(plain[0]), plain[0].shape[1] - 1)
    shifted_lead = np.minimum(_leading_zeros(shifted[0]), shifted[0].shape[1] - 1)
    valid &= _formable(plain[0][np.arange(rows.size), plant_lead], plain[1], law_tfs)
    poles, solved = _eigvals(matrix[rows])
    valid &= solved
    verdicts = _verdicts(poles, h[rows], model_description(discrete, False))
    formed = _loop_polynomials((plain[0], plant_lead, plain[1]),
                               (shifted[0], shifted_lead, shifted[1]), law_tfs, valid)
    for k, j in enumerate(rows):
        if valid[k]:
            step = float(h[j])
            law, law_shifted = law_tfs[0][law_tfs[1][k]][:2]
            plant_tf = plain[0][k, plant_lead[k]:], plain[1][k]
            plant_shifted = shifted[0][k, shifted_lead[k]:], shifted[1][k]
            model = LoopModel(plant_tf, law, steps * step, step, (plant_shifted, law_shifted))
            if formed[k] is not None:
                num, den, x_num, x_den = formed[k]
                with_formed_loop(model, Loop.prevalidated(num, den, step, steps * step,
                                                          (x_num, x_den)))
            out[j] = (verdicts[k], model)
    return out


def _loop_polynomials(plant: tuple[np.ndarray, np.ndarray, np.ndarray],
                      plant_shifted: tuple[np.ndarray, np.ndarray, np.ndarray],
                      law_tfs: tuple[list[tuple], np.ndarray], valid: np.ndarray
                      ) -> list[tuple[np.ndarray, ...] | None]:
    """The coefficients ``LoopModel.loop`` gives its ``Loop`` (num, den, and the pair in
    x = z − 1, read-only, leading zeros dropped) of each valid row, None for a row whose
    loop ``Loop`` would reject (or whose products np.convolve sums in another order).

    ``plant`` and ``plant_shifted``: (num rows, their leading zeros, den rows); the
    laws as ``_law_tfs`` gives them. The products of rows of one size are taken together
    (``convolve_many``), the controller's factor first as ``LoopModel.loop`` takes it.
    """
    entries, position = law_tfs
    sizes = np.array([[law[0].size, law[1].size, x_law[0].size, x_law[1].size]
                      for law, x_law, *_ in entries], int).reshape(-1, 4)
    keys = np.column_stack([plant[1], plant_shifted[1], sizes[position]])
    found: list[tuple[np.ndarray, ...] | None] = [None] * valid.size
    for key in _unique_rows(keys[valid]):
        rows = np.flatnonzero(valid & np.all(keys == key, axis=1))
        at, among = np.unique(position[rows], return_inverse=True)
        laws = [np.stack([entries[k][pair][part] for k in at])[among]
                for pair, part in ((0, 0), (0, 1), (1, 0), (1, 1))]
        factors = [plant[0][rows, key[0]:], plant[2][rows], plant_shifted[0][rows, key[1]:],
                   plant_shifted[2][rows]]
        if any(min(law.shape[1], factor.shape[1]) >= _IN_ORDER_TERMS
               for law, factor in zip(laws, factors, strict=True)):
            continue
        num, den, x_num, x_den = (convolve_many(law, factor)
                                  for law, factor in zip(laws, factors, strict=True))
        leads = [_leading_zeros(array) for array in (num, den, x_num, x_den)]
        ok = (leads[1] < den.shape[1]) & (num.shape[1] - leads[0] <= den.shape[1] - leads[1])
        for array in (num, den, x_num, x_den):
            ok &= np.all(np.isfinite(array), axis=1)
            array.flags.writeable = False
        columns = [_trimmed_rows(array, lead) for array, lead in
                   zip((num, den, x_num, x_den), leads, strict=True)]
        for row, flag, *polynomials in zip(rows.tolist(), ok.tolist(), *columns, strict=True):
            if flag:
                found[row] = tuple(polynomials)
    return found


def _trimmed_rows(array: np.ndarray, lead: np.ndarray) -> list[np.ndarray]:
    """Each row of ``array`` without its ``lead`` leading zeros ([0.0] if all are): views."""
    starts = np.minimum(lead, array.shape[1] - 1)
    if not starts.any():
        return list(array)
    return [row[start:] for row, start in zip(array, starts.tolist(), strict=True)]


def convolve_many(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``np.convolve(a[k], v[k])`` of each row pair (rows, n) and (rows, m), value for
    value while the shorter factor has fewer than ``_IN_ORDER_TERMS`` terms: the longer
    factor (a on a tie) runs in ascending order, each sum from 0.0, as its dot does."""
    if v.shape[1] > a.shape[1]:
        a, v = v, a
    n, m = a.shape[1], v.shape[1]
    out = np.empty((a.shape[0], n + m - 1))
    for k in range(n + m - 1):
        total = np.zeros(a.shape[0])
        for j in range(max(0, k - m + 1), min(k, n - 1) + 1):
            total = total + a[:, j] * v[:, k - j]
        out[:, k] = total
    return out


def _verdicts(poles: np.ndarray, h: np.ndarray, model: str) -> list[ClosedLoopStability]:
    """``verdict_of_poles`` of each row of poles (variants, n) at its period h (s).

    A row of real eigenvalues is real, as eigvals gives it for its matrix alone."""
    real = np.all(poles.imag == 0, axis=1)
    radius = np.max(np.abs(poles), axis=1, initial=0.0)
    nonzero = np.abs(poles) > 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):  # poles at 0 are left out below
        continuous = np.log(poles.astype(complex)) / h[:, None]
    every = np.all(nonzero, axis=1)
    stable = radius < 1 - STABLE_TOL
    return [ClosedLoopStability(poles[k].real if real[k] else poles[k],
                                continuous[k] if every[k] else continuous[k][nonzero[k]],
                                float(radius[k]), bool(stable[k]), model)
            for k in range(poles.shape[0])]


def _distinct_laws(laws: Sequence[tuple[np.ndarray, ...]]
                   ) -> tuple[list[tuple[np.ndarray, ...]], np.ndarray]:
    """The distinct laws (matrices alike to the bit) and the position of each law among
    them; a law object met again is not compared again (variants share controllers)."""
    by_id: dict[int, int] = {}
    by_value: dict[tuple, int] = {}
    distinct: list[tuple[np.ndarray, ...]] = []
    position = np.empty(len(laws), int)
    for k, law in enumerate(laws):
        found = by_id.get(id(law))
        if found is None:
            found = by_value.setdefault(tuple((m.shape, m.tobytes()) for m in law),
                                        len(distinct))
            if found == len(distinct):
                distinct.append(law)
            by_id[id(law)] = found
        position[k] = found
    return distinct, position


def _law_tfs(distinct: Sequence[tuple[np.ndarray, ...]], position: np.ndarray
             ) -> tuple[list[tuple], np.ndarray]:
    """C(z) plain and shifted, with its leading coefficients (``_formable``), of each
    of the ``distinct`` laws (all of one order), and the ``position`` of each row's."""
    entries = []
    for (num, den), shifted in _law_transfer_functions(distinct):
        nonzero = np.flatnonzero(num)
        finite = bool(np.all(np.isfinite(num)) and np.all(np.isfinite(den)))
        # A law of zero gains leads with 0 (Loop's num is [0]).
        lead = (num[nonzero[0]] if nonzero.size else 0.0) if finite else np.nan
        entries.append(((num, den), shifted, lead, den[0]))
    return entries, position


def _law_transfer_functions(laws: Sequence[tuple[np.ndarray, ...]]) -> list[tuple]:
    """``law_transfer_function`` (plain, shifted) of laws (A, B, C, D) of one order, stacked.

    The factors z common to num and den are dropped as it drops them; in x = z − 1 each
    is divided out as np.polydiv by x + 1 does (q[k] = r[k], r[k+1] −= q[k]). A law
    whose polynomials np.poly would give complex goes through ``law_transfer_function``.
    """
    A, B, C, D = (np.stack([law[k] for law in laws]) for k in range(4))
    found: list[tuple | None] = [None] * len(laws)
    if A.shape[-1]:
        d = D[:, 0, 0]
        num, den, ok = _transfer_functions(A, B, C, d)
        shifted_num, shifted_den, shifted_ok = _transfer_functions(A - np.eye(A.shape[-1]), B,
                                                                   C, d)
        both = (num == 0) & (den == 0)
        common = np.minimum(_leading_zeros(~both[:, ::-1]), den.shape[1] - 1)
        lead = np.minimum(_leading_zeros(shifted_num), shifted_num.shape[1] - 1)
        ok &= shifted_ok
        for key in np.unique(np.stack([common, lead], axis=1)[ok], axis=0):
            rows = np.flatnonzero(ok & (common == key[0]) & (lead == key[1]))
            size = den.shape[1] - key[0]
            x_num, x_den = shifted_num[rows, key[1]:], shifted_den[rows]
            for _ in range(key[0]):
                x_num, x_den = _divide_by_x_plus_1(x_num), _divide_by_x_plus_1(x_den)
            arrays = (-num[rows, :size], den[rows, :size].copy(), -x_num, x_den.copy())
            for array in arrays:
                array.flags.writeable = False
            for k, row in enumerate(rows):
                found[row] = ((arrays[0][k], arrays[1][k]), (arrays[2][k], arrays[3][k]))
    return [entry if entry is not None else
            (law_transfer_function(*law), law_transfer_function(*law, shifted=True))
            for entry, law in zip(found, laws, strict=True)]


def _divide_by_x_plus_1(p: np.ndarray) -> np.ndarray:
    """``np.polydiv(row, [1.0, 1.0])[0]`` of each row, value for value."""
    if p.shape[1] == 1:
        return np.zeros_like(p)
    r = p + 0.0
    quotient = np.empty((p.shape[0], p.shape[1] - 1))
    for k in range(p.shape[1] - 1):
        quotient[:, k] = r[:, k]
        r[:, k + 1] = r[:, k + 1] - quotient[:, k] * 1.0
    return quotient


def _formable(plant_lead: np.ndarray, plant_den: np.ndarray,
              law_tfs: tuple[list[tuple], np.ndarray]) -> np.ndarray:
    """False where ``LoopModel.loop`` would reject the loop or lead with another term: L's
    leading coefficients (the law's first nonzero times the plant's, np.convolve's first
    term) finite and not vanishing. ``check_well_posed`` always passes here: the sampled
    plant is strictly proper (y[k] reads u[k − 1]), so L(∞) = 0.
    """
    entries, position = law_tfs
    law_lead, law_den0 = (np.array([entry[k] for entry in entries], float)[position]
                          for k in (2, 3))
    with np.errstate(all="ignore"):
        lead_num, lead_den = law_lead * plant_lead, law_den0 * plant_den[:, 0]
        return (((np.abs(lead_num) > _TINY) | (law_lead == 0)) & (np.abs(lead_num) < np.inf)
                & (np.abs(lead_den) > _TINY) & (np.abs(lead_den) < np.inf))


def _transfer_functions(A: np.ndarray, B: np.ndarray, C: np.ndarray, d: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``LinearPlant.transfer_function`` of stacked SISO (A, B, C, D[0, 0]): num with its
    leading zeros, den, and a mask False where np.poly would give complex coefficients
    (or where they are not finite)."""
    (roots, roots_ok), (closed_roots, closed_ok) = _eigvals(A), _eigvals(A - B @ C)
    den, den_real = poly_many(roots)
    closed, closed_real = poly_many(closed_roots)
    num = feedthrough_numerator(closed.real, den.real, d[:, None])
    finite = np.all(np.isfinite(num), axis=1) & np.all(np.isfinite(den), axis=1)
    return num, den.real, den_real & closed_real & finite & roots_ok & closed_ok


def poly_many(roots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.poly`` of each row of ``roots`` (variants, n), value for value.

    Returns the monic coefficients (variants, n + 1), complex when the roots are, and a
    mask True where np.poly's are real (every complex root with its conjugate): there the
    real part is np.poly's result. Complex products and sums as np.convolve forms them
    (a BLAS dot: real and imaginary parts summed apart).
    """
    rows, n = roots.shape
    a = np.zeros((rows, n + 1), roots.dtype)
    a[:, 0] = 1.0
    if not np.iscomplexobj(roots):
        for k in range(n):
            z = roots[:, k:k + 1]
            last = -z[:, 0] * a[:, k]
            a[:, 1:k + 1] = a[:, 1:k + 1] - z * a[:, :k]
            a[:, k + 1] = last
        return a, np.ones(rows, bool)
    for k in range(n):
        zr, zi = -roots[:, k:k + 1].real, -roots[:, k:k + 1].imag
        pr, pi = a[:, :k].real, a[:, :k].imag
        cr, ci = a[:, 1:k + 1].real, a[:, 1:k + 1].imag
        xr, xi = a[:, k].real, a[:, k].imag
        last = (xr * zr[:, 0] - xi * zi[:, 0]) + 1j * (xr * zi[:, 0] + xi * zr[:, 0])
        a[:, 1:k + 1] = ((pr * zr + cr) - pi * zi) + 1j * (pr * zi + (pi * zr + ci))
        a[:, k + 1] = last
    closed = np.all(np.sort(roots, axis=1) == np.sort(roots.conj(), axis=1), axis=1)
    return a, closed


def roots_many(p: np.ndarray, trailing: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.roots`` of each row of ``p`` (variants, m): no leading zeros, exactly
    ``trailing`` trailing ones. Companion-matrix eigenvalues, then the zero roots; and a
    mask False where np.roots would raise (a companion matrix not finite)."""
    rows, m = p.shape
    core = p[:, :m - trailing]
    N = core.shape[1]
    found, ok = np.zeros((rows, 0)), np.ones(rows, bool)
    if N > 1:
        companion = np.zeros((rows, N - 1, N - 1), p.dtype)
        companion[:, 1:, :-1] = np.eye(N - 2)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            companion[:, 0, :] = -core[:, 1:] / core[:, :1]
        found, ok = _eigvals(companion)
    return np.concatenate([found, np.zeros((rows, trailing), found.dtype)], axis=1), ok


def _eigvals(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.linalg.eigvals`` of each matrix of a stack (LAPACK per matrix, as alone), and
    a mask False where it would raise (not finite, or no convergence): NaN there."""
    ok = np.all(np.isfinite(matrices), axis=(-2, -1))
    safe = np.where(ok[:, None, None], matrices, 0.0)
    try:
        return np.linalg.eigvals(safe), ok
    except np.linalg.LinAlgError:
        values = np.full(matrices.shape[:-1], np.nan, complex)
        for k in np.flatnonzero(ok):
            try:
                values[k] = np.linalg.eigvals(safe[k])
            except np.linalg.LinAlgError:
                ok[k] = False
        return values, ok


def _unique_rows(keys: np.ndarray) -> np.ndarray:
    """``np.unique(keys, axis=0)``, without its sort when every row is alike (a sweep's)."""
    if keys.shape[0] and np.all(keys == keys[:1]):
        return keys[:1]
    return np.unique(keys, axis=0)


def _leading_zeros(p: np.ndarray) -> np.ndarray:
    """Count of exact zeros before each row's first nonzero (the row size if none)."""
    nonzero = p != 0
    return np.where(nonzero.any(axis=1), nonzero.argmax(axis=1), p.shape[1])


def _trailing_zeros(p: np.ndarray) -> np.ndarray:
    """Count of exact zeros after each row's last nonzero."""
    return _leading_zeros(p[:, ::-1])


