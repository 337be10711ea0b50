"""Computed torque (inverse dynamics) for the two-link arm, sampled.

At each sample, from the measured state (q, q̇) and the reference rows [q_d; q̇_d; q̈_d]:

    v = q̈_d + Kd·(q̇_d − q̇) + Kp·(q_d − q),    τ = M̂(q)·v + Ĉ(q, q̇)·q̇ + ĝ(q)

(Spong, Hutchinson & Vidyasagar, *Robot Modeling and Control*, 2006, §8.3), τ held until
the next sample. M̂, Ĉ, ĝ are the arm's own terms (``arm_terms``, the expressions the
plant is built from) with the controller's parameters, so with an exact model the error
e = q_d − q obeys ë + Kd·ė + Kp·e = 0 between samples up to the hold.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ctrlrun.plants.linear import LinearPlant
from ctrlrun.plants.nonlinear import compile_model
from ctrlrun.plants.nonlinear_library import arm_terms
from ctrlrun.plants.nonlinear_model import NonlinearModel
from ctrlrun.sim.ops import NUMPY, Ops
from ctrlrun.spec.computed_torque import ComputedTorque as ComputedTorqueSpec

__all__ = ["ComputedTorqueController", "computed_torque_controller", "inverse_dynamics_model"]

_STATES = ("q1", "q2", "q1_dot", "q2_dot")
_JOINTS = 2


@dataclass(frozen=True)
class ComputedTorqueController:
    """Per-joint gains ``kp`` (1/s²), ``kd`` (1/s), the model's (name, value) parameters
    (``overrides``: those that differ from the plant's) and the state x_eq the linear law
    is taken at."""

    kp: tuple[float, float]
    kd: tuple[float, float]
    model_params: tuple[tuple[str, float], ...]
    overrides: tuple[tuple[str, float], ...]
    x_eq: tuple[float, ...]
    sample_time: float

    n_states = 0
    internal_names = ("v1", "v2")
    traceable = True
    measures_state = True
    reads_reference_derivatives = True
    parameters: tuple[str, ...] = ()

    def initial_state(self, r_before: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """No memory: the law is static in (q, q̇, q_d, q̇_d, q̈_d)."""
        return np.zeros(0)

    def step(self, z: Any, r: Any, y: Any, ops: Ops) -> tuple[Any, Any, Any]:
        """One sample: ((), τ, v) from reference rows [q_d; q̇_d; q̈_d] and [y; x]."""
        n = _JOINTS
        x = y[n: n + 2 * n]
        q, dq = x[:n], x[n:]
        v = (r[2 * n: 3 * n] + ops.mv(np.diag(self.kd), r[n: 2 * n] - dq)
             + ops.mv(np.diag(self.kp), r[:n] - q))
        law = compile_model(inverse_dynamics_model(self.model_params)).h
        p = np.array([value for _, value in self.model_params])
        if ops is NUMPY:
            tau = np.asarray(law(x, v, p, 0.0), dtype=float).ravel()
        else:
            tau = law(x, v, p, 0.0)
        return ops.vertcat(), tau, ops.vertcat(v)

    def rows(self) -> list[tuple[str, str]]:
        """The report's rows: gains, model, and the error dynamics they give (continuous
        textbook values, exact model, hold ignored)."""
        model = ("the plant's parameters (exact)" if not self.overrides else
                 "the plant's, except " + ", ".join(f"{n} = {v:.6g}" for n, v in self.overrides))
        dynamics = "; ".join(
            f"joint {j + 1}: ω_n = {math.sqrt(kp):.4g} rad/s, ζ = {kd / (2 * math.sqrt(kp)):.4g}"
            for j, (kp, kd) in enumerate(zip(self.kp, self.kd, strict=True)))
        return [
            ("kp", ", ".join(f"{k:.6g}" for k in self.kp) + " 1/s²"),
            ("kd", ", ".join(f"{k:.6g}" for k in self.kd) + " 1/s"),
            ("law", "τ = M̂(q)·v + Ĉ(q, q̇)·q̇ + ĝ(q), v = q̈_d + Kd·(q̇_d − q̇) + Kp·(q_d − q), "
                    "zero-order hold"),
            ("model M̂, Ĉ, ĝ", model),
            ("error dynamics (continuous, exact model)",
             f"ë + Kd·ė + Kp·e = 0, exponentially stable for Kp, Kd > 0: {dynamics}"),
        ]

    def feedback_state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of the law linearised at (x_eq, r = q_eq at rest), from [y; x].

        No state: D = [0 | ∂τ/∂x − M̂(q_eq)·[Kp, Kd]], in deviations.
        """
        compiled = compile_model(inverse_dynamics_model(self.model_params))
        _, _, tau_x, tau_v = (np.array(m, dtype=float) for m in compiled.jacobian(
            np.array(self.x_eq), np.zeros(_JOINTS), compiled.p, 0.0))
        gains = np.hstack([np.diag(self.kp), np.diag(self.kd)])
        law = tau_x - tau_v @ gains
        return (np.zeros((0, 0)), np.zeros((0, _JOINTS + len(_STATES))), np.zeros((_JOINTS, 0)),
                np.hstack([np.zeros((_JOINTS, _JOINTS)), law]))


@functools.lru_cache(maxsize=16)
def inverse_dynamics_model(params: tuple[tuple[str, float], ...]) -> NonlinearModel:
    """τ = M(q)·v + C(q, q̇)·q̇ + g(q) as the output of a model with inputs v1, v2.

    Written from ``arm_terms`` so the law and the plant share one set of formulas; the
    model's dynamics are zero (only its output is used), compiled by ``compile_model``.
    """
    terms = arm_terms()
    torques = tuple(
        f"({terms.M[i][0]})*v1 + ({terms.M[i][1]})*v2 + ({terms.C[i][0]})*q1_dot"
        f" + ({terms.C[i][1]})*q2_dot + ({terms.g[i]})" for i in range(_JOINTS))
    return NonlinearModel(states=_STATES, inputs=("v1", "v2"), params=params,
                          equations=("0",) * len(_STATES),
                          outputs=tuple(zip(("tau1", "tau2"), torques, strict=True)),
                          x0=(0.0,) * len(_STATES), x_eq=(0.0,) * len(_STATES), u_eq=(0.0, 0.0))


def computed_torque_controller(spec: ComputedTorqueSpec, plant: LinearPlant,
                               model: NonlinearModel, sample_time: float
                               ) -> ComputedTorqueController:
    """The law of ``spec`` on the arm ``model``: its parameters, each replaced by the one
    ``model_params`` names (lc and I as resolved for the plant unless named)."""
    override = spec.model_params.model_dump(exclude_none=True)
    params = tuple((name, float(override.get(name, value))) for name, value in model.params)
    plant_params = dict(model.params)
    overrides = tuple((name, value) for name, value in params if value != plant_params[name])
    point = plant.operating_point
    x_eq = tuple(float(v) for v in point.x) if point is not None else model.x_eq
    return ComputedTorqueController(
        kp=(float(spec.kp[0]), float(spec.kp[1])), kd=(float(spec.kd[0]), float(spec.kd[1])),
        model_params=params, overrides=overrides, x_eq=x_eq, sample_time=sample_time)
