"""Nonlinear plants: CasADi models of the expressions, their linearisation and sampling.

A :class:`~ctrlrun.plants.nonlinear_model.NonlinearModel` is compiled once (memoised on
its value) to CasADi SX functions f(x, u, p, t) = dx/dt and h(x, u, p, t) = y and their
Jacobians. :func:`linearize` gives the LinearPlant, in deviations, at an operating
point; :class:`SampledNonlinearPlant` is the plant the engine steps: the input is held
over each simulation step ``h`` and the state integrated with fixed-step RK4 (traced
into the compiled rollout) or CVODES (numerically, in the Python loop).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ctrlrun.errors import NumericalRangeError, SimulationDivergedError
from ctrlrun.plants.linear import LinearPlant, OperatingPoint
from ctrlrun.plants.nonlinear_model import NonlinearModel
from ctrlrun.sim.ops import NUMPY, Ops
from ctrlrun.spec import plants as spec
from ctrlrun.spec.controllers import Linearize as PointSpec
from ctrlrun.spec.expressions import Ops as ExpressionOps
from ctrlrun.spec.expressions import evaluate, parse_expression

__all__ = ["EQUILIBRIUM_TOLERANCE", "CompiledModel", "SampledNonlinearPlant",
           "casadi_expression_ops", "compile_model", "design_point", "equilibrium_note",
           "linearize", "nonlinear_model", "operating_point_text", "rk4_function"]

EQUILIBRIUM_TOLERANCE = 1e-9
"""Largest |f(x_eq, u_eq)| (relative to 1 + the state's scale) accepted as an equilibrium."""
Integrator = Literal["rk4", "cvodes"]


@dataclass(frozen=True, eq=False)
class CompiledModel:
    """CasADi functions of a model; every one takes (x, u, p, t).

    ``f`` gives dx/dt, ``h`` y, ``jacobian`` (A, B, C, D) = (∂f/∂x, ∂f/∂u, ∂h/∂x,
    ∂h/∂u); ``p`` holds the parameter values in the model's order; ``uses_time`` says
    whether an expression reads ``t``.
    """

    model: NonlinearModel
    f: Any
    h: Any
    jacobian: Any
    p: np.ndarray
    uses_time: bool


def nonlinear_model(plant: spec.NonlinearPlant) -> NonlinearModel:
    """The NonlinearModel of a ``kind: nonlinear`` spec (outputs default to the states)."""
    states = tuple(plant.states)
    outputs = plant.outputs if plant.outputs is not None else {s: s for s in states}
    rows = (*((f"d{s}/dt", plant.equations[s]) for s in states),
            *((f"output {name}", text) for name, text in outputs.items()),
            *((name, f"{value:g}") for name, value in plant.params.items()))
    x_eq = tuple(plant.equilibrium.x.get(s, 0.0) for s in states)
    u_eq = tuple(plant.equilibrium.u.get(u, 0.0) for u in plant.inputs)
    rows = (*rows, ("equilibrium", operating_point_text(states, plant.inputs, x_eq, u_eq)))
    return NonlinearModel(
        states=states,
        inputs=tuple(plant.inputs),
        params=tuple(plant.params.items()),
        equations=tuple(plant.equations[s] for s in states),
        outputs=tuple(outputs.items()),
        x0=tuple(plant.states.values()),
        x_eq=x_eq,
        u_eq=u_eq,
        description=rows,
    )


def compile_model(model: NonlinearModel) -> CompiledModel:
    """Parse and compile ``model`` to CasADi SX functions (memoised on its dynamics: a model
    that differs only in x0 or its description reuses them)."""
    return dataclasses.replace(_compiled_dynamics(model.dynamics()), model=model)


@functools.lru_cache(maxsize=32)
def _compiled_dynamics(model: NonlinearModel) -> CompiledModel:
    import casadi as ca

    names = (*model.states, *model.inputs, *(name for name, _ in model.params))
    x = ca.SX.sym("x", len(model.states))
    u = ca.SX.sym("u", len(model.inputs))
    p = ca.SX.sym("p", len(model.params))
    t = ca.SX.sym("t")
    env: dict[str, Any] = {"t": t}
    env.update({name: x[i] for i, name in enumerate(model.states)})
    env.update({name: u[i] for i, name in enumerate(model.inputs)})
    env.update({name: p[i] for i, (name, _) in enumerate(model.params)})
    ops = casadi_expression_ops()
    parsed = [parse_expression(text, names) for text in model.equations]
    parsed_outputs = [parse_expression(text, names) for _, text in model.outputs]
    dx = ca.vertcat(*(ca.SX(evaluate(e, env, ops)) for e in parsed))
    y = ca.vertcat(*(ca.SX(evaluate(e, env, ops)) for e in parsed_outputs))
    arguments = [x, u, p, t]
    labels = ["x", "u", "p", "t"]
    jacobian = ca.Function("jacobian", arguments, [ca.jacobian(dx, x), ca.jacobian(dx, u),
                                                   ca.jacobian(y, x), ca.jacobian(y, u)],
                           labels, ["A", "B", "C", "D"])
    return CompiledModel(
        model=model,
        f=ca.Function("f", arguments, [dx], labels, ["dx"]),
        h=ca.Function("h", arguments, [y], labels, ["y"]),
        jacobian=jacobian,
        p=np.array([value for _, value in model.params], dtype=float),
        uses_time=any("t" in e.names for e in (*parsed, *parsed_outputs)),
    )


def linearize(model: NonlinearModel, x: Any, u: Any) -> LinearPlant:
    """The Jacobian linearisation of ``model`` at state ``x`` and input ``u`` (t = 0).

    The result is in deviations from the point: its ``operating_point`` holds
    (x, u, y = h(x, u)), its ``x0`` is the model's x0 − x. Whether ``x, u`` is an
    equilibrium is :func:`equilibrium_note`'s business.

    Raises
    ------
    NumericalRangeError
        A Jacobian or the output is not finite at the point (the model is undefined there).
    """
    x, u = _vector(x), _vector(u)
    A, B, C, D, y = _jacobians(model.dynamics(), tuple(x.tolist()), tuple(u.tolist()))
    x.flags.writeable = u.flags.writeable = False
    return LinearPlant(A, B, C, D, np.array(model.x0) - x, state_names=model.states,
                       description=model.description, operating_point=OperatingPoint(x, u, y))


@functools.lru_cache(maxsize=64)
def _jacobians(dynamics: NonlinearModel, x: tuple[float, ...], u: tuple[float, ...]
               ) -> tuple[np.ndarray, ...]:
    """(A, B, C, D, y = h(x, u)) at the point, read-only (memoised on the dynamics and the
    point: a repeat run or a sweep of x0 linearises once)."""
    compiled = compile_model(dynamics)
    A, B, C, D = (np.array(m, dtype=float).reshape(m.shape)
                  for m in compiled.jacobian(x, u, compiled.p, 0.0))
    y = np.array(compiled.h(x, u, compiled.p, 0.0), dtype=float).ravel()
    for name, array in (("A", A), ("B", B), ("C", C), ("D", D), ("y", y)):
        if not np.all(np.isfinite(array)):
            where = operating_point_text(dynamics.states, dynamics.inputs, x, u)
            raise NumericalRangeError(
                f"the model cannot be linearised at {where}: {name} is not finite there (an "
                f"expression is undefined or overflows at that point, e.g. sqrt or log of a "
                f"negative number); choose another equilibrium", stage="linearize")
        array.flags.writeable = False
    return A, B, C, D, y


def design_point(model: NonlinearModel, at: PointSpec | None
                 ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(x, u) where designs linearise ``model``: the controller's ``linearize:`` point
    ``at``, else the model's equilibrium.

    ``at.x`` and ``at.u`` are lists in the model's order or maps from name to value; a
    name a map leaves out takes its equilibrium value (as ``x0:`` does). Names and
    lengths were checked by the spec.
    """
    if at is None:
        return model.x_eq, model.u_eq

    def resolved(values: list[float] | dict[str, float], names: Sequence[str],
                 default: tuple[float, ...]) -> tuple[float, ...]:
        if isinstance(values, list):
            return tuple(float(v) for v in values)
        return tuple(float(values.get(name, d)) for name, d in zip(names, default, strict=True))

    return (resolved(at.x, model.states, model.x_eq),
            resolved(at.u, model.inputs, model.u_eq))


def equilibrium_note(model: NonlinearModel, x: Any, u: Any) -> str | None:
    """None at an equilibrium (f(x, u, t = 0) ≈ 0), else a sentence saying it is not."""
    return _equilibrium_note(model, tuple(_vector(x).tolist()), tuple(_vector(u).tolist()))


@functools.lru_cache(maxsize=32)
def _equilibrium_note(model: NonlinearModel, x_point: tuple[float, ...],
                      u_point: tuple[float, ...]) -> str | None:
    """:func:`equilibrium_note` at a point given as tuples (memoised: a run asks thrice)."""
    compiled = compile_model(model)
    x, u = _vector(x_point), _vector(u_point)
    residual = np.array(compiled.f(x, u, compiled.p, 0.0), dtype=float).ravel()
    scale = 1.0 + np.abs(x)
    if np.all(np.abs(residual) <= EQUILIBRIUM_TOLERANCE * scale):
        return None
    worst = int(np.argmax(np.abs(residual) / scale))
    return (f"the linearisation point is not an equilibrium: d{model.states[worst]}/dt = "
            f"{residual[worst]:.4g} there (|f(x, u)| should be ≈ 0); the linear model holds "
            f"only near it and momentarily")


def operating_point_text(states: Sequence[str], inputs: Sequence[str], x: Any, u: Any) -> str:
    """``x = (theta = 0, omega = 0), u = (u = 0)``: a point named in words."""
    def named(names: Sequence[str], values: Any) -> str:
        return ", ".join(f"{n} = {float(v):.6g}" for n, v in zip(names, values, strict=True))

    return f"x = ({named(states, x)}), u = ({named(inputs, u)})"


@dataclass(frozen=True)
class SampledNonlinearPlant:
    """A nonlinear plant stepped every ``h`` (s) with the input held over the step.

    State ξ = [x; u[k−1]; t]: the plant state, the last input (outputs may read u) and
    the time (f and h may read t). ``integrator`` ``rk4`` takes ``substeps`` classical
    Runge-Kutta steps per ``h`` and is traceable into the compiled rollout; ``cvodes``
    integrates each step to ``rtol``/``atol`` and runs in the Python loop only. Equal
    settings give equal (hashable) plants, so compiled rollouts are shared by value.
    """

    model: NonlinearModel
    h: float
    integrator: Integrator = "rk4"
    substeps: int = 1
    rtol: float = 1e-8
    atol: float = 1e-10

    @property
    def traceable(self) -> bool:
        """True when ``step`` can be traced into CasADi (RK4; CVODES cannot)."""
        return self.integrator == "rk4"

    @property
    def n_states(self) -> int:
        return len(self.model.states)

    @property
    def n_inputs(self) -> int:
        return len(self.model.inputs)

    @property
    def n_outputs(self) -> int:
        return len(self.model.outputs)

    @property
    def n_augmented(self) -> int:
        """Length of ξ: states, the last input and the time."""
        return self.n_states + self.n_inputs + 1

    def initial_state(self, x0: np.ndarray, u0: np.ndarray | None = None) -> np.ndarray:
        """ξ at k = 0: state ``x0`` (absolute), last input ``u0`` (zeros), t = 0."""
        past = np.zeros(self.n_inputs) if u0 is None else np.asarray(u0, float)
        return np.concatenate([np.asarray(x0, float), past, [0.0]])

    def step(self, xi: Any, u: Any, ops: Ops) -> Any:
        """ξ[k+1]: the state integrated over [t, t + h) with ``u`` held."""
        if ops is NUMPY:
            return _numeric(self).step(xi, u)
        return _step_function(self.model, self.h, self.substeps)(xi, u)

    def output(self, xi: Any, ops: Ops) -> Any:
        """y at t_k⁻: h(x[k], u[k−1], p, t_k)."""
        if ops is NUMPY:
            return _numeric(self).output(xi)
        return _output_functions(self.model)[0](xi)

    def output_after(self, xi: Any, u: Any, ops: Ops) -> Any:
        """y at t_k⁺, once u[k] is applied: h(x[k], u[k], p, t_k)."""
        if ops is NUMPY:
            return _numeric(self).output_after(xi, u)
        return _output_functions(self.model)[1](xi, u)


def _vector(values: Any) -> np.ndarray:
    return np.array(values, dtype=float).ravel()


def casadi_expression_ops() -> ExpressionOps:
    """The expression language on CasADi SX: every function, comparisons as SX."""
    import casadi as ca

    def fold(function: Callable[[Any, Any], Any]) -> Callable[..., Any]:
        return lambda *args: functools.reduce(function, args)

    return ExpressionOps(
        name="casadi",
        number=float,
        functions={
            "sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "exp": ca.exp, "log": ca.log,
            "sqrt": ca.sqrt, "abs": ca.fabs, "tanh": ca.tanh, "sign": ca.sign,
            "atan2": ca.atan2, "min": fold(ca.fmin), "max": fold(ca.fmax),
            "sat": lambda x, lo, hi: ca.fmin(ca.fmax(x, lo), hi),
        },
        pow=ca.power,
        if_else=lambda condition, then, otherwise: ca.if_else(condition, then(), otherwise()),
    )


def _split(model: NonlinearModel, xi: Any) -> tuple[Any, Any, Any]:
    """(x, u[k−1], t) of an augmented state."""
    n, nu = len(model.states), len(model.inputs)
    return xi[:n], xi[n: n + nu], xi[n + nu]


@functools.lru_cache(maxsize=32)
def rk4_function(model: NonlinearModel, h: float, substeps: int) -> Any:
    """CasADi function (x, u, t) -> x(t + h): ``substeps`` classical RK4 steps, u held.

    The plant's integrator; nonlinear MPC predicts with the same function.
    """
    import casadi as ca

    compiled = compile_model(model)
    x0 = ca.SX.sym("x", len(model.states))
    u = ca.SX.sym("u", len(model.inputs))
    t = ca.SX.sym("t")
    p = ca.DM(compiled.p)
    dt = h / substeps

    def f(state: Any, time: Any) -> Any:
        return compiled.f(state, u, p, time)

    x = x0
    for j in range(substeps):
        tj = t + j * dt
        k1 = f(x, tj)
        k2 = f(x + dt / 2 * k1, tj + dt / 2)
        k3 = f(x + dt / 2 * k2, tj + dt / 2)
        k4 = f(x + dt * k3, tj + dt)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("rk4", [x0, u, t], [x], ["x", "u", "t"], ["x_next"]).expand()


@functools.lru_cache(maxsize=32)
def _step_function(model: NonlinearModel, h: float, substeps: int) -> Any:
    """CasADi function (ξ, u) -> ξ[k+1] of ``substeps`` RK4 steps over ``h`` (s)."""
    import casadi as ca

    n, nu = len(model.states), len(model.inputs)
    xi = ca.SX.sym("xi", n + nu + 1)
    u = ca.SX.sym("u", nu)
    x, _, t = _split(model, xi)
    x_next = rk4_function(model, h, substeps)(x, u, t)
    return ca.Function("step", [xi, u], [ca.vertcat(x_next, u, t + h)]).expand()


@functools.lru_cache(maxsize=32)
def _output_functions(model: NonlinearModel) -> tuple[Any, Any]:
    """CasADi functions ξ -> y(t_k⁻) and (ξ, u) -> y(t_k⁺)."""
    import casadi as ca

    compiled = compile_model(model)
    xi = ca.SX.sym("xi", len(model.states) + len(model.inputs) + 1)
    u = ca.SX.sym("u", len(model.inputs))
    x, u_before, t = _split(model, xi)
    p = ca.DM(compiled.p)
    before = ca.Function("output", [xi], [compiled.h(x, u_before, p, t)]).expand()
    after = ca.Function("output_after", [xi, u], [compiled.h(x, u, p, t)]).expand()
    return before, after


@functools.lru_cache(maxsize=32)
def _cvodes_function(model: NonlinearModel, h: float, rtol: float, atol: float) -> Any:
    """CasADi function (ξ, u) -> ξ[k+1] through a CVODES integrator over [0, h]."""
    import casadi as ca

    compiled = compile_model(model)
    n, nu = len(model.states), len(model.inputs)
    x = ca.SX.sym("x", n)
    u = ca.SX.sym("u", nu)
    start = ca.SX.sym("t_k")
    tau = ca.SX.sym("tau")
    ode = compiled.f(x, u, ca.DM(compiled.p), start + tau)
    solver = ca.integrator("plant", "cvodes", {"x": x, "p": ca.vertcat(u, start), "t": tau,
                                               "ode": ode},
                           0.0, h, {"reltol": rtol, "abstol": atol, "max_num_steps": 100_000})
    xi = ca.MX.sym("xi", n + nu + 1)
    v = ca.MX.sym("u", nu)
    x_k, _, t_k = _split(model, xi)
    x_next = solver(x0=x_k, p=ca.vertcat(v, t_k))["xf"]
    return ca.Function("step", [xi, v], [ca.vertcat(x_next, v, t_k + h)])


class _Buffered:
    """A CasADi function called through preallocated buffers (about 0.2 µs a call)."""

    def __init__(self, function: Any) -> None:
        self._buffer, self._evaluate = function.buffer()
        self._inputs = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self._output = np.zeros(function.nnz_out(0))
        for i, array in enumerate(self._inputs):
            self._buffer.set_arg(i, memoryview(array))
        self._buffer.set_res(0, memoryview(self._output))

    def __call__(self, *arguments: np.ndarray) -> np.ndarray:
        for array, value in zip(self._inputs, arguments, strict=True):
            array[:] = value
        self._evaluate()
        return self._output.copy()


@dataclass(frozen=True)
class _NumericPlant:
    """The numeric step and outputs of one sampled plant."""

    step: Callable[[np.ndarray, np.ndarray], np.ndarray]
    output: Callable[[np.ndarray], np.ndarray]
    output_after: Callable[[np.ndarray, np.ndarray], np.ndarray]


@functools.lru_cache(maxsize=32)
def _numeric(plant: SampledNonlinearPlant) -> _NumericPlant:
    """Buffered numeric functions of ``plant`` (built once per plant value)."""
    before, after = _output_functions(plant.model)
    if plant.integrator == "cvodes":
        step = _cvodes_function(plant.model, plant.h, plant.rtol, plant.atol)
        return _NumericPlant(_Called(step), _Buffered(before), _Buffered(after))
    step = _step_function(plant.model, plant.h, plant.substeps)
    return _NumericPlant(_Buffered(step), _Buffered(before), _Buffered(after))


class _Called:
    """A CVODES step called with arrays; a failed integration is a SimulationDivergedError."""

    def __init__(self, function: Any) -> None:
        self._function = function

    def __call__(self, xi: np.ndarray, u: np.ndarray) -> np.ndarray:
        try:
            return np.array(self._function(xi, u), dtype=float).ravel()
        except RuntimeError as err:
            t = float(xi[-1])
            raise SimulationDivergedError(
                f"simulation failed at t = {t:.6g} s: CVODES could not integrate the step "
                f"({str(err).strip().splitlines()[-1][:200]}); the plant is too stiff for "
                f"the tolerances or its solution leaves the range", stage="simulate", t=t,
            ) from err
