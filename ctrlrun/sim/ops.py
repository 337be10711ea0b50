"""Math backends: one step function, evaluated with NumPy or traced into CasADi.

Controllers and plants write their update once against this small namespace; the
engine runs it numerically (general path) or traces it symbolically and compiles the
whole rollout (fast path). Both give the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["NUMPY", "Ops", "casadi_ops"]


@dataclass(frozen=True)
class Ops:
    """The operations a step function may use beyond + − * / and slicing."""

    name: str
    mv: Callable[[np.ndarray, Any], Any]
    vertcat: Callable[..., Any]
    fmin: Callable[[Any, Any], Any]
    fmax: Callable[[Any, Any], Any]
    if_else: Callable[[Any, Any, Any], Any]
    logic_and: Callable[[Any, Any], Any]
    logic_or: Callable[[Any, Any], Any]


def _np_vertcat(*parts: Any) -> np.ndarray:
    if not parts:
        return np.zeros(0)
    return np.concatenate([np.atleast_1d(np.asarray(p, dtype=float)) for p in parts])


NUMPY = Ops(
    name="numpy",
    mv=np.dot,
    vertcat=_np_vertcat,
    fmin=np.minimum,
    fmax=np.maximum,
    if_else=np.where,
    logic_and=np.logical_and,
    logic_or=np.logical_or,
)


def _size(part: Any) -> int:
    """Number of entries of a CasADi or NumPy value."""
    return part.numel() if hasattr(part, "numel") else int(np.size(part))


def casadi_ops() -> Ops:
    """The CasADi backend (imports casadi on first use)."""
    import casadi as ca

    def mv(matrix: Any, x: Any) -> Any:
        # A symbolic matrix (a plant's entries as inputs) keeps its own sparsity.
        if not isinstance(matrix, ca.SX):
            # Structural zeros dropped: the traced graph holds only real multiplications.
            matrix = ca.sparsify(ca.DM(np.atleast_2d(matrix)))
        if matrix.shape[1] == 0:
            # A static plant has no states: CasADi slices an empty x as 1x0, not 0x1.
            return ca.DM.zeros(matrix.shape[0], 1)
        return ca.mtimes(matrix, x)

    def vertcat(*parts: Any) -> Any:
        # CasADi slices an empty range as 1x0, which vertcat would count as a row.
        return ca.vertcat(*(part for part in parts if _size(part)))

    return Ops(
        name="casadi",
        mv=mv,
        vertcat=vertcat,
        fmin=ca.fmin,
        fmax=ca.fmax,
        if_else=ca.if_else,
        logic_and=ca.logic_and,
        logic_or=ca.logic_or,
    )
