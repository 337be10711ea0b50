"""The named plants of ``kind: library``, as continuous linear models."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ctrlrun.plants.linear import LinearPlant, from_transfer_function
from ctrlrun.spec import plants as spec

__all__ = ["library_plant"]

Rows = tuple[tuple[str, str], ...]


def library_plant(plant: spec.LibraryPlant) -> LinearPlant:
    """Build the numeric model of a library plant spec."""
    p = plant.params
    # The params are flat (numbers, words): their field values as model_dump gives them,
    # read without its serialisation (a sweep builds thousands of plants).
    rows = (("model", plant.model), *((k, f"{v:g}" if isinstance(v, float) else str(v))
                                      for k, v in vars(p).items() if v is not None))
    if isinstance(plant, spec.FirstOrder):
        return from_transfer_function([p.K], [p.tau, 1.0], 0.0, rows)
    if isinstance(plant, spec.SecondOrder):
        return from_transfer_function([p.K * p.wn**2], [1.0, 2 * p.zeta * p.wn, p.wn**2], 0.0, rows)
    if isinstance(plant, spec.Fopdt):
        return from_transfer_function([p.K], [p.T, 1.0], p.L, rows)
    if isinstance(plant, spec.MassSpringDamper):
        A = np.array([[0.0, 1.0], [-p.k / p.m, -p.b / p.m]])
        B = np.array([[0.0], [1.0 / p.m]])
        return _siso(A, B, [1.0, 0.0], ("position", "velocity"), rows)
    if isinstance(plant, spec.DcMotor):
        return _dc_motor(p, rows)
    if isinstance(plant, spec.Oven):
        return LinearPlant(
            A=np.array([[-p.loss]]),
            B=np.array([[p.gain]]),
            C=np.array([[1.0]]),
            D=np.zeros((1, 1)),
            x0=np.array([p.T_ambient]),
            offset=np.array([p.loss * p.T_ambient]),
            state_names=("temperature",),
            description=rows,
        )
    raise TypeError(f"no library model for {plant.model!r}")


def _dc_motor(p: spec.DcMotorParams, rows: Rows) -> LinearPlant:
    """States [angle, speed] (L neglected) or [angle, speed, current]; u is voltage."""
    if p.L is None:
        A = np.array([[0.0, 1.0], [0.0, -(p.b + p.Kt * p.Ke / p.R) / p.J]])
        B = np.array([[0.0], [p.Kt / (p.J * p.R)]])
        names: tuple[str, ...] = ("angle", "speed")
    else:
        A = np.array(
            [[0.0, 1.0, 0.0], [0.0, -p.b / p.J, p.Kt / p.J], [0.0, -p.Ke / p.L, -p.R / p.L]]
        )
        B = np.array([[0.0], [0.0], [1.0 / p.L]])
        names = ("angle", "speed", "current")
    C = np.zeros(len(names))
    C[0 if p.output == "angle" else 1] = 1.0
    return _siso(A, B, C, names, rows)


def _siso(A: np.ndarray, B: np.ndarray, C: ArrayLike, names: tuple[str, ...],
          rows: Rows) -> LinearPlant:
    n = A.shape[0]
    return LinearPlant(A, B, np.array([C], float), np.zeros((1, 1)), np.zeros(n), 0.0, None,
                       names, rows)
