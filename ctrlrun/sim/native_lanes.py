"""One CasADi period function rolled out for many variants at once, in lane-batched C.

From the instruction list of an SX Function (x, w, p) -> (x⁺, a, b) ctrlrun writes C in
which every work variable is a vector over a block of variants (GCC/Clang vector
extension: ``v5 = v3 * v4;`` on 4 doubles with AVX, 2 with SSE2) and every instruction
one vector operation, so that one instruction serves a block of variants (loops of
scalars over the block were left unvectorised by GCC 12). An outer loop runs over
blocks of variants, an inner one over periods; a variant's signals are read in place
and its outputs written to its own contiguous block. Each lane evaluates exactly
the C expression CasADi's own code generator writes for the instruction (the same libm
calls, no contraction into fused multiply-adds), so a variant's numbers equal the
scalar compiled loop's (``ctrlrun.sim.native``) bit for bit. The library is built and
cached by ``native.load_function``. Every output of ``a`` and the first rows of ``b``
are watched in the loop: a variant whose value left ``±limit`` or became non-finite is
flagged, so that only those need a closer look. :func:`compile_lane_rows` writes only
chosen output entries, one row of samples per recorded signal and the rows of a signal
one after the other (a sweep's metrics read three of a loop's eight rows: the others
are computed and watched, never stored).
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ctrlrun.sim.native import load_function, optimisation

__all__ = ["LaneRows", "LaneScan", "compile_lane_rows", "compile_lanes", "vector_width"]

#: lanes(x0s, signals, params, limit, periods) -> (a, b, flagged): see compile_lanes.
LaneScan = Callable[[np.ndarray, Sequence[Sequence[np.ndarray]], np.ndarray, float, int],
                    tuple[np.ndarray, np.ndarray, np.ndarray]]
#: rows(x0s, signals, params, limit, periods) -> (recorded, flagged): see compile_lane_rows.
LaneRows = Callable[[np.ndarray, Sequence[Sequence[np.ndarray]], np.ndarray, float, int],
                    tuple[np.ndarray, np.ndarray]]
#: A recorded entry: (output 1 a or 2 b, its nonzero, the step of the period it is at).
Record = tuple[int, int, int]
_SYMBOL = "ctrlrun_lanes"

# Each operation as CasADi's code generator prints it (casadi/core/calculus.hpp, C99)
# but on vectors of the GCC/Clang vector extension (V of doubles, M the matching 64-bit
# integers, a comparison gives M of -1 or 0): arithmetic is IEEE per lane as in scalar
# C; comparisons and logic give 0. or 1. (B2D); a select is done on the bits (SEL).
# fmin and fmax are the selects glibc computes (the other operand when one is NaN, the
# first when equal); fabs clears the sign bit as fabs does. Functions of libm run per lane.
_BINARY = {
    "ADD": "{x}+{y}", "SUB": "{x}-{y}", "MUL": "{x}*{y}", "DIV": "{x}/{y}",
    "LT": "B2D({x}<{y})", "LE": "B2D({x}<={y})", "EQ": "B2D({x}=={y})",
    "NE": "B2D({x}!={y})", "AND": "B2D(({x}!=ZERO)&({y}!=ZERO))",
    "OR": "B2D(({x}!=ZERO)|({y}!=ZERO))", "IF_ELSE_ZERO": "(V)(((M)({x}!=ZERO))&(M){y})",
    "FMIN": "SEL(({x}<={y})|({y}!={y}),{x},{y})", "FMAX": "SEL(({x}>={y})|({y}!={y}),{x},{y})",
}
_BINARY_LIBM = {"POW": "pow", "CONSTPOW": "pow", "ATAN2": "atan2", "FMOD": "fmod",
                "REMAINDER": "remainder", "COPYSIGN": "copysign", "HYPOT": "hypot"}
_UNARY = {
    "ASSIGN": "{x}", "NEG": "-{x}", "TWICE": "TWO*{x}", "INV": "ONE/{x}", "SQ": "{x}*{x}",
    "NOT": "B2D({x}==ZERO)", "FABS": "(V)((M){x}&ABS)",
    "SIGN": "SEL({x}<ZERO,-ONE,SEL({x}>ZERO,ONE,{x}))",
}
_UNARY_LIBM = {name.upper(): name for name in (
    "sqrt", "exp", "log", "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh",
    "tanh", "asinh", "acosh", "atanh", "floor", "ceil", "erf", "log1p", "expm1")}

_TEMPLATE = """#include <math.h>
#define L {lanes}
typedef double V __attribute__((vector_size(8 * L)));
typedef long long M __attribute__((vector_size(8 * L)));
#define B2D(m) ((V)((M)(m) & (M)ONE))
#define SEL(m, a, b) ((V)(((M)(m) & (M)(a)) | (~(M)(m) & (M)(b))))
void ctrlrun_lanes(long long n_blocks, long long n, long long n_samples, const double* x0,
                   const double* const* sources, const double* p, double* a, double* b,
                   double limit, unsigned char* flagged) {{
  const V ZERO = {zero}, ONE = {one}, TWO = {two}, LIMIT = {limit};
  const M ABS = {abs};
  long long blk, k, c[{substeps}];
  int i, j;
  for (blk = 0; blk < n_blocks; ++blk) {{
    V x[{nx}], xn[{nx}], pv[{np}], {work};
    M bad = {{0}};
    const double* in[{n_sources}][L];
    {outputs};
    for (j = 0; j < L; ++j) {{
      long long variant = blk * L + j;
      for (i = 0; i < {nx_real}; ++i) x[i][j] = x0[variant * {nx_real} + i];
      for (i = 0; i < {np_real}; ++i) pv[i][j] = p[variant * {np_real} + i];
      for (i = 0; i < {n_sources}; ++i) in[i][j] = sources[variant * {n_sources} + i];
{pointers}
    }}
    for (k = 0; k < n; ++k) {{
      for (i = 0; i < {substeps}; ++i)  /* the last sample held past the end */
        c[i] = k * {substeps} + i < n_samples ? k * {substeps} + i : n_samples - 1;
{body}
      for (i = 0; i < {nx_real}; ++i) x[i] = xn[i];
    }}
    for (j = 0; j < L; ++j) flagged[blk * L + j] = bad[j] != 0;
  }}
}}
"""


def vector_width() -> tuple[int, list[str]]:
    """Variants a block evaluates together and the compiler flags for it: 4 with AVX
    where this x86 processor has it (its vector of doubles; 1.4× faster than SSE2 here,
    measured), else 2 (SSE2 or NEON, every x86-64 and arm64). The flag is part of the
    library's cache name, so a processor without AVX never loads that library."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return 2, []
    flags = next((line.split(":", 1)[1].split() for line in info.splitlines()
                  if line.startswith("flags")), [])
    return (4, ["-mavx"]) if "avx" in flags else (2, [])


def _broadcast(value: str, lanes: int) -> str:
    """A vector initializer of ``value`` in every lane."""
    return "{" + ", ".join([value] * lanes) + "}"


def compile_lanes(step: Any, sources: Sequence[tuple[int, int, int]], substeps: int,
                  watched_b_rows: int) -> tuple[LaneScan | None, str | None]:
    """``step``, an SX Function (x, w, p) -> (x⁺, a, b) of dense columns, as a
    :data:`LaneScan`, or (None, why not: an operation without a lane form, no compiler,
    a failed build).

    Entry i of a period's w is read in place from a variant's signal arrays: entry i is
    ``sources[i]`` = (array, row, step), the sample ``k·substeps + step`` of that row in
    period k (the last sample held past the end). The scan takes x0s (variants, nx), per
    variant its signal arrays (each float64, C-ordered, one column per sample), params
    (variants, np), the limit and the number of periods; it returns a (variants, periods,
    na), b (variants, periods, nb) — each variant's block contiguous, its period k at
    [k] — and ``flagged`` (variants,), True where a value of a or of b's first
    ``watched_b_rows`` rows left ±limit or was not finite.
    """
    na, nb = step.nnz_out(1), step.nnz_out(2)
    outputs = "double *oa[L], *ob[L]"
    pointers = (f"      oa[j] = a + variant * n * {na};\n"
                f"      ob[j] = b + variant * n * {nb};")
    function, why = _build(step, sources, substeps, watched_b_rows, outputs, pointers, None,
                           "lanes")
    if function is None:
        return None, why
    return functools.partial(_run, function, *_sizes(step, sources)), None


def compile_lane_rows(step: Any, sources: Sequence[tuple[int, int, int]], substeps: int,
                      watched_b_rows: int, rows: Sequence[Sequence[Record]]
                      ) -> tuple[LaneRows | None, str | None]:
    """``step`` as :func:`compile_lanes` builds it, but storing only the entries ``rows``
    name, as a :data:`LaneRows`; or (None, why not).

    Row r of the record holds, in period k, each (output, nonzero, step) of ``rows[r]``
    at sample ``k·substeps + step`` (a sample past the grid's last is not written); a
    value held over a period (u) names each step. The scan takes what a LaneScan takes
    and returns ``recorded`` (rows, variants, samples), each (variants, samples) slice
    C-contiguous, and ``flagged`` as a LaneScan's: every output is still watched.
    """
    stored: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for row, entries in enumerate(rows):
        for argument, nz, at in entries:
            stored.setdefault((argument, nz), []).append((row, at))
    outputs = f"double *o[{max(1, len(rows))}][L]"
    pointers = (f"      for (i = 0; i < {len(rows)}; ++i)\n"
                f"        o[i][j] = a + (i * n_blocks * L + variant) * n_samples;")
    function, why = _build(step, sources, substeps, watched_b_rows, outputs, pointers, stored,
                           f"rows{len(rows)}")
    if function is None:
        return None, why
    return functools.partial(_run_rows, function, len(rows), substeps, *_sizes(step, sources)), None


def _build(step: Any, sources: Sequence[tuple[int, int, int]], substeps: int,
           watched_b_rows: int, outputs: str, pointers: str,
           stored: dict[tuple[int, int], list[tuple[int, int]]] | None, suffix: str
           ) -> tuple[Any | None, str]:
    """The lane C of ``step`` with its outputs declared by ``outputs``, pointed per lane by
    ``pointers`` and stored as ``stored`` says (None: a and b whole), compiled and typed;
    or (None, why not)."""
    lanes, flags = vector_width()
    body, why = _body(step, sources, watched_b_rows, lanes, substeps, stored)
    if body is None:
        return None, why
    sizes = [step.nnz_in(i) for i in range(3)]
    work = ", ".join(f"v{i}" for i in range(max(1, _work_size(step))))
    n_sources = 1 + max((array for array, _, _ in sources), default=0)
    source = _TEMPLATE.format(
        lanes=lanes, zero=_broadcast("0.", lanes), one=_broadcast("1.", lanes),
        two=_broadcast("2.", lanes), limit=_broadcast("limit", lanes),
        abs=_broadcast("0x7fffffffffffffffLL", lanes), substeps=substeps,
        n_sources=n_sources, nx=max(1, sizes[0]), nx_real=sizes[0], np=max(1, sizes[2]),
        np_real=sizes[2], work=work, outputs=outputs, pointers=pointers, body=body)
    level = optimisation(source, "-O3")
    function, failure = load_function(f"{step.name()}_{suffix}", source, [level, *flags],
                                      _SYMBOL)
    if function is None:
        return None, failure
    function.argtypes = [ctypes.c_longlong, ctypes.c_longlong, ctypes.c_longlong,
                         *[ctypes.c_void_p] * 5, ctypes.c_double, ctypes.c_void_p]
    function.restype = None
    return function, ""


def _sizes(step: Any, sources: Sequence[tuple[int, int, int]]
           ) -> tuple[int, tuple[int, ...], tuple[int, ...]]:
    """(lanes, the step's sizes (nx, nw, np, na, nb), the rows each signal array needs)."""
    sizes = tuple([step.nnz_in(i) for i in range(3)] + [step.nnz_out(1), step.nnz_out(2)])
    n_sources = 1 + max((array for array, _, _ in sources), default=0)
    rows = tuple(1 + max((row for array, row, _ in sources if array == i), default=-1)
                 for i in range(n_sources))
    return vector_width()[0], sizes, rows


def _body(step: Any, sources: Sequence[tuple[int, int, int]], watched_b_rows: int,
          lanes: int, substeps: int = 1,
          stored: dict[tuple[int, int], list[tuple[int, int]]] | None = None
          ) -> tuple[str | None, str]:
    """The C of one period over the lanes, or (None, the operation it cannot write);
    outputs stored whole, or as ``stored`` maps (output, nonzero) to (row, step)s."""
    import casadi as ca

    names = {getattr(ca, name): name[3:] for name in dir(ca) if name.startswith("OP_")}
    lines = []
    written: set[tuple[int, int]] = set()
    for k in range(step.n_instructions()):
        op = names.get(step.instruction_id(k), str(step.instruction_id(k)))
        inputs, outputs = step.instruction_input(k), step.instruction_output(k)
        target = f"v{outputs[0]}"
        x, y = (f"v{i}" for i in [*inputs, 0, 0][:2])
        if op == "INPUT":
            argument, nz = inputs
            if argument == 1:
                array, row, at = sources[nz]
                lines.append(f"for (j = 0; j < L; ++j) "
                             f"{target}[j] = in[{array}][j][{row} * n_samples + c[{at}]];")
                continue
            value = ("x", "", "pv")[argument] + f"[{nz}]"
        elif op == "OUTPUT":
            lines.append(_output(outputs[0], outputs[1], x, step, watched_b_rows,
                                 substeps, stored))
            if not lines[-1]:  # neither stored nor watched
                lines.pop()
            written.add((outputs[0], outputs[1]))
            continue
        elif op == "CONST":
            value = "(V)" + _broadcast(_constant(step.instruction_constant(k)), lanes)
        elif op in _BINARY:
            value = _BINARY[op].format(x=x, y=y)
        elif op in _UNARY:
            value = _UNARY[op].format(x=x)
        elif op in _BINARY_LIBM or op in _UNARY_LIBM:
            call = (f"{_BINARY_LIBM[op]}({x}[j], {y}[j])" if op in _BINARY_LIBM
                    else f"{_UNARY_LIBM[op]}({x}[j])")
            lines.append(f"for (j = 0; j < L; ++j) {target}[j] = {call};")
            continue
        else:
            return None, f"the period uses CasADi operation {op}, which has no lane form"
        lines.append(f"{target} = {value};")
    expected = {(argument, nz) for argument in range(3) for nz in range(step.nnz_out(argument))}
    if written != expected:  # np.empty would show through
        return None, "the period leaves an output entry unwritten"
    return "\n".join("      " + line for line in lines), ""


def _output(argument: int, nz: int, value: str, step: Any, watched_b_rows: int,
            substeps: int, stored: dict[tuple[int, int], list[tuple[int, int]]] | None
            ) -> str:
    """The C that writes the vector ``value`` to output ``argument`` at nonzero ``nz``,
    whole or where ``stored`` says (and watches it, for a and b's first rows)."""
    if argument == 0:
        return f"xn[{nz}] = {value};"
    if stored is None:
        name = ("oa", "ob")[argument - 1]
        store = (f"for (j = 0; j < L; ++j) "
                 f"{name}[j][k * {step.nnz_out(argument)} + {nz}] = {value}[j];")
    else:
        stores = []
        for row, at in stored.get((argument, nz), []):
            write = f"for (j = 0; j < L; ++j) o[{row}][j][k * {substeps} + {at}] = {value}[j];"
            # A step past the grid's last sample (the last period padded) is not written.
            stores.append(write if at == 0 else f"if (k * {substeps} + {at} < n_samples) {write}")
        store = " ".join(stores)
    if argument == 1 or nz < watched_b_rows:
        store += f" bad |= ~((V)((M){value} & ABS) <= LIMIT);"
    return store


def _constant(value: float) -> str:
    """A double constant as exact C (the shortest repr rounds back to the same bits)."""
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    return repr(float(value))


def _work_size(step: Any) -> int:
    """Work variables the instructions use (one more than the largest index)."""
    import casadi as ca

    largest = -1
    for k in range(step.n_instructions()):
        op = step.instruction_id(k)
        if op != ca.OP_OUTPUT:
            largest = max(largest, step.instruction_output(k)[0])
    return largest + 1


def _run(function: Any, lanes: int, sizes: tuple[int, ...], rows: tuple[int, ...],
         x0s: np.ndarray, signals: Sequence[Sequence[np.ndarray]], params: np.ndarray,
         limit: float, n_periods: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every variant's rollout through ``function``, padded to whole blocks by repeating
    the last variant (its copies' outputs dropped)."""
    n_variants = len(signals)
    n_blocks, n_samples, x0s, params, table = _arguments(lanes, sizes, rows, x0s, signals,
                                                         params)
    padded = n_blocks * lanes
    a = np.empty((padded, n_periods, sizes[3]))
    b = np.empty((padded, n_periods, sizes[4]))
    flagged = np.zeros(padded, dtype=np.uint8)
    function(n_blocks, n_periods, n_samples, x0s.ctypes.data, table.ctypes.data,
             params.ctypes.data, a.ctypes.data, b.ctypes.data, float(limit),
             flagged.ctypes.data)
    return a[:n_variants], b[:n_variants], flagged[:n_variants].astype(bool)


def _run_rows(function: Any, n_rows: int, substeps: int, lanes: int, sizes: tuple[int, ...],
              rows: tuple[int, ...], x0s: np.ndarray, signals: Sequence[Sequence[np.ndarray]],
              params: np.ndarray, limit: float, n_periods: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """Every variant's recorded rows through ``function`` (as ``_run``, blocks padded)."""
    n_variants = len(signals)
    n_blocks, n_samples, x0s, params, table = _arguments(lanes, sizes, rows, x0s, signals,
                                                         params)
    padded = n_blocks * lanes
    if n_periods > -(-n_samples // substeps):  # C writes raw memory
        raise ValueError(f"lanes: {n_periods} periods of {substeps} steps overrun "
                         f"{n_samples} samples")
    recorded = np.empty((n_rows, padded, n_samples))
    flagged = np.zeros(padded, dtype=np.uint8)
    function(n_blocks, n_periods, n_samples, x0s.ctypes.data, table.ctypes.data,
             params.ctypes.data, recorded.ctypes.data, None, float(limit),
             flagged.ctypes.data)
    return recorded[:, :n_variants], flagged[:n_variants].astype(bool)


def _arguments(lanes: int, sizes: tuple[int, ...], rows: tuple[int, ...], x0s: np.ndarray,
               signals: Sequence[Sequence[np.ndarray]], params: np.ndarray
               ) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray]:
    """(blocks, samples, x0s, params, the signals' pointer table) for the C, padded to
    whole blocks by repeating the last variant (checked: C reads raw memory)."""
    n_variants = len(signals)
    n_samples = signals[0][0].shape[1]
    pointers = []
    known: dict[tuple[int, int], int] = {}  # a sweep's variants share most signal arrays
    for arrays in signals:
        for source, (array, needed) in enumerate(zip(arrays, rows, strict=True)):
            pointer = known.get((id(array), source))
            if pointer is None:
                if (array.dtype != np.float64 or not array.flags.c_contiguous
                        or array.ndim != 2 or array.shape[1] != n_samples
                        or array.shape[0] < needed):
                    raise ValueError(f"lanes: a signal must be float64, C-ordered, of at least "
                                     f"{needed} rows of {n_samples} samples: got {array.dtype} "
                                     f"{array.shape}")  # C reads raw memory
                pointer = known[id(array), source] = array.ctypes.data
            pointers.append(pointer)
    n_blocks = -(-n_variants // lanes)
    extra = n_blocks * lanes - n_variants
    x0s = _rows(x0s, sizes[0], n_variants, extra)
    params = _rows(params, sizes[2], n_variants, extra)
    pointers += pointers[-len(rows):] * extra
    return n_blocks, n_samples, x0s, params, np.array(pointers, dtype=np.uintp)


def _rows(array: np.ndarray, width: int, n_variants: int, extra: int) -> np.ndarray:
    """(variants + extra, width) float64 C-contiguous, the last row repeated (checked:
    C reads raw memory)."""
    array = np.ascontiguousarray(array, dtype=np.float64)
    if array.shape != (n_variants, width):
        raise ValueError(f"lanes: expected shape {(n_variants, width)}, got {array.shape}")
    return np.concatenate([array, np.repeat(array[-1:], extra, axis=0)]) if extra else array
