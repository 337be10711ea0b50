"""A CasADi step function iterated in native code, built by the system C compiler, cached.

CasADi generates C for a step function (x, w, p) -> (x⁺, a, b); ctrlrun adds a loop that
calls it once per column of w, carrying x and writing column k of a and b, and the C
compiler (``$CC``, else ``cc``, ``gcc`` or ``clang`` on ``PATH``) builds both into a shared
library, called through ctypes once per chunk of columns. (CasADi's own ``mapaccum`` of
the step, compiled and called through its buffer interface, gives the same numbers but
takes about 15 % longer a step and a call from Python per block.) The library is named by
the SHA-256 of the source, the compiler command, its flags (always ``-ffp-contract=off``:
no fused multiply-add, so that the numbers are the virtual machine's on every processor)
and the compiler binary (size,
mtime), so it is compiled once per machine and every later run, in any process, loads
it. It is written to a temporary file in the cache folder and renamed into place, so a
reader never sees half a file and concurrent runs at worst compile twice; nothing in the
folder is ever deleted but ctrlrun's own temporary file after a failed compile.

Cache folder: ``$CTRLRUN_CACHE_DIR``, else ``$XDG_CACHE_HOME/ctrlrun``, else
``~/.cache/ctrlrun``; the libraries live in its ``c/`` subfolder as ``<name>-<hash>.so``.
When no compiler is found or the compile fails, :func:`compile_scan` returns the reason
instead of a loop — the caller runs the virtual machine and says why.
:func:`load_function` is that build and cache for any C source (``native_lanes`` uses it).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CACHE_ENV", "Scan", "cache_folder", "compile_scan", "find_compiler", "load_function",
           "optimisation"]

#: scan(x, w, p, a, b): the step over every column of w, x updated in place.
Scan = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]
CACHE_ENV = "CTRLRUN_CACHE_DIR"
_CANDIDATES = ("cc", "gcc", "clang")
# Optimisation by source size: -O2 on a few hundred kB of generated C takes seconds, -O1
# about half of that for nearly the same speed on straight-line code.
_LARGE_SOURCE_CHARS = 500_000
_COMPILE_TIMEOUT_S = 300.0
_SCAN_SYMBOL = "ctrlrun_scan"
# The loop ctrlrun adds to CasADi's C: {step} and the sizes are filled in per function.
_SCAN_TEMPLATE = """
CASADI_SYMBOL_EXPORT void ctrlrun_scan(long long n, casadi_real* x, const casadi_real* w,
                                       const casadi_real* p, casadi_real* a, casadi_real* b) {{
  const casadi_real* arg[{sz_arg}];
  casadi_real* res[{sz_res}];
  casadi_int iw[{sz_iw}];
  casadi_real work[{sz_w}];
  casadi_real next[{nx_alloc}];
  long long k;
  int i;
  for (k = 0; k < n; ++k) {{
    arg[0] = x;
    arg[1] = w + k * {nw};
    arg[2] = p;
    res[0] = next;
    res[1] = a + k * {na};
    res[2] = b + k * {nb};
    {step}(arg, res, iw, work, 0);
    for (i = 0; i < {nx}; ++i) x[i] = next[i];
  }}
}}
"""


def find_compiler() -> tuple[list[str] | None, str]:
    """The C compiler command (``$CC`` split as a shell would, else the first of cc, gcc,
    clang on ``PATH``) and a description of it, or (None, why none was found)."""
    given = os.environ.get("CC", "").strip()
    if given:
        command = shlex.split(given)
        path = shutil.which(command[0])
        if path is None:
            return None, f"no C compiler: CC={given!r} is not an executable on PATH"
        return [path, *command[1:]], path
    for name in _CANDIDATES:
        path = shutil.which(name)
        if path is not None:
            return [path], path
    return None, f"no C compiler: CC is unset and none of {', '.join(_CANDIDATES)} is on PATH"


def cache_folder() -> Path:
    """ctrlrun's cache folder: $CTRLRUN_CACHE_DIR, $XDG_CACHE_HOME/ctrlrun or ~/.cache/ctrlrun."""
    given = os.environ.get(CACHE_ENV)
    if given:
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "ctrlrun"


def compile_scan(step: Any) -> tuple[Scan | None, str | None]:
    """``step``, a CasADi Function (x, w, p) -> (x⁺, a, b) of dense column vectors, as a
    compiled :data:`Scan`; or (None, reason).

    A library already in the cache is loaded without compiling. Never raises for a missing
    or failing compiler, an unwritable cache or a library that does not load: the reason
    says which, so that the caller can fall back to CasADi's virtual machine.
    """
    import casadi as ca

    generator = ca.CodeGenerator(f"{step.name()}.c", {"with_header": False})
    generator.add(step)
    sizes = (step.nnz_in(0), step.nnz_in(1), step.nnz_in(2), step.nnz_out(1), step.nnz_out(2))
    source = generator.dump() + _SCAN_TEMPLATE.format(
        step=step.name(), sz_arg=step.sz_arg(), sz_res=step.sz_res(),
        sz_iw=max(1, step.sz_iw()), sz_w=max(1, step.sz_w()), nx=sizes[0],
        nx_alloc=max(1, sizes[0]), nw=sizes[1],
        na=sizes[3], nb=sizes[4])
    loop, failure = load_function(step.name(), source, [optimisation(source)], _SCAN_SYMBOL)
    if loop is None:
        return None, failure
    loop.argtypes = [ctypes.c_longlong, *[ctypes.c_void_p] * 5]
    loop.restype = None
    return functools.partial(_scan, loop, sizes), None


def optimisation(source: str, level: str = "-O2") -> str:
    """``level``, or -O1 for a large source (``_LARGE_SOURCE_CHARS``: the compile time)."""
    return "-O1" if len(source) > _LARGE_SOURCE_CHARS else level


def load_function(name: str, source: str, flags: list[str], symbol: str
                  ) -> tuple[Any | None, str]:
    """The function ``symbol`` of ``source`` compiled with ``flags`` (plus IEEE-exact
    ``-ffp-contract=off``: no fused multiply-add, the virtual machine's roundings),
    from the cache or built into it; or (None, why not)."""
    command, compiler = find_compiler()
    if command is None:
        return None, compiler
    flags = [*flags, "-ffp-contract=off", "-fPIC", "-shared"]
    path = _library_path(name, source, command, flags)
    if not path.exists():
        failure = _compile(source, [*command, *flags], path)
        if failure is not None:
            return None, failure
    try:
        return getattr(ctypes.CDLL(str(path)), symbol), ""
    except (OSError, AttributeError) as error:
        return None, f"the compiled library {path} did not load: {error}"


def _scan(loop: Any, sizes: tuple[int, ...], x: np.ndarray, w: np.ndarray, p: np.ndarray,
          a: np.ndarray, b: np.ndarray) -> None:
    """Run the compiled loop over the columns of ``w`` (x updated in place); every array
    float64 and Fortran-contiguous, of the step's sizes (checked: C reads raw memory)."""
    n = w.shape[1]
    shapes = ((sizes[0],), (sizes[1], n), (sizes[2],), (sizes[3], n), (sizes[4], n))
    for array, shape in zip((x, w, p, a, b), shapes, strict=True):
        if array.dtype != np.float64 or array.shape != shape or not array.flags.f_contiguous:
            raise ValueError(f"scan: expected a float64 Fortran array of shape {shape}, got "
                             f"{array.dtype} {array.shape}")
    loop(n, x.ctypes.data, w.ctypes.data, p.ctypes.data, a.ctypes.data, b.ctypes.data)


def _library_path(name: str, source: str, command: list[str], flags: list[str]) -> Path:
    """Where the library of this source, compiler and flags lives in the cache."""
    binary = os.stat(command[0])
    identity = "\0".join([source, *command, *flags, str(binary.st_size), str(binary.st_mtime_ns)])
    digest = hashlib.sha256(identity.encode()).hexdigest()[:32]
    return cache_folder() / "c" / f"{name}-{digest}.so"


def _compile(source: str, command: list[str], path: Path) -> str | None:
    """Compile ``source`` (C on stdin) into ``path`` atomically; None, or why it failed."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=".tmp",
                                             dir=path.parent)
        os.close(handle)
    except OSError as error:
        return f"the cache folder {path.parent} is not writable ({error.strerror})"
    try:
        done = subprocess.run([*command, "-x", "c", "-", "-o", temporary, "-lm"], input=source,
                              capture_output=True, text=True, timeout=_COMPILE_TIMEOUT_S,
                              check=False)
        if done.returncode != 0:
            first = (done.stderr.strip().splitlines() or ["no message"])[0]
            return f"the C compiler failed ({shlex.join(command)}, exit {done.returncode}: {first})"
        os.replace(temporary, path)
        return None
    except subprocess.TimeoutExpired:
        return f"the C compiler took over {_COMPILE_TIMEOUT_S:g} s ({shlex.join(command)})"
    except OSError as error:
        return f"the C compiler could not run ({shlex.join(command)}: {error.strerror})"
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
