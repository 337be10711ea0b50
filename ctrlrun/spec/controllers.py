"""Controllers of the experiment language."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, Field, model_validator

from ctrlrun.spec.base import Coefficient, Finite, NonNegative, Positive, StrictModel, field_error
from ctrlrun.spec.hinf import Hinf
from ctrlrun.spec.plants import Root

__all__ = [
    "TUNING_ALIASES",
    "TUNING_METHODS",
    "Controller",
    "Derivative",
    "Gains",
    "Hinf",
    "Kalman",
    "Linearize",
    "Lqr",
    "Luenberger",
    "Mpc",
    "MpcBounds",
    "MpcConstraints",
    "MpcSoft",
    "Nmpc",
    "NmpcConstraints",
    "Observer",
    "OpenLoop",
    "Pid",
    "SetpointWeight",
    "StateFeedback",
    "Tuning",
    "check_mpc_sizes",
    "check_nmpc_sizes",
    "check_state_feedback_sizes",
]

TUNING_METHODS = ("zn_step", "zn_ultimate", "tyreus_luyben", "cohen_coon", "simc", "amigo",
                  "imc", "lambda", "optimal")
# DESIGN.md's long spellings of the Ziegler–Nichols methods.
TUNING_ALIASES = {"ziegler_nichols_step": "zn_step", "ziegler_nichols_ultimate": "zn_ultimate"}


class Derivative(StrictModel):
    """What the D term differentiates, and its first-order filter.

    Give ``filter_time_constant`` Tf (s; 0 is the ideal derivative) or
    ``filter_coefficient`` N (Tf = Td/N); with neither, N = 10.
    """

    on: Literal["error", "measurement"] = "measurement"
    filter_time_constant: NonNegative | None = None
    filter_coefficient: Positive | None = None

    @model_validator(mode="after")
    def _one_filter(self) -> Derivative:
        if self.filter_time_constant is not None and self.filter_coefficient is not None:
            raise field_error(
                "filter_coefficient",
                "expected filter_time_constant or filter_coefficient, got both",
            )
        return self


class SetpointWeight(StrictModel):
    """P acts on b·r − y, D on c·r − y; c defaults from ``derivative.on``."""

    b: Finite = 1.0
    c: Finite | None = None


class Tuning(StrictModel):
    """Gains computed when the experiment is compiled, from the plant model.

    FOPDT-based rules identify K, L, T from the simulated open-loop step (``fit``);
    ultimate-gain rules take Ku, Tu from the frequency response. ``tau_c`` is SIMC's τc
    or IMC/lambda's λ (s); ``optimal`` minimises ``objective`` subject to
    Ms <= ``max_sensitivity``.
    """

    method: Literal[TUNING_METHODS + tuple(TUNING_ALIASES)]  # type: ignore[valid-type]
    type: Literal["P", "PI", "PD", "PID"] = "PID"
    tau_c: Positive | None = None
    fit: Literal["two_point", "tangent"] = "two_point"
    objective: Literal["iae", "ise", "itae"] = "iae"
    max_sensitivity: Annotated[float, Field(gt=1.0)] = 1.4


class Pid(StrictModel):
    """PID in parallel (kp, ki, kd) or standard (kp, ti, td) form.

    u = kp·(b·r − y) + ki·∫(r − y)dt + kd·d/dt(c·r − y), the derivative filtered by
    1/(Tf·s + 1), the output saturated to ``output_limits`` with anti-windup.
    """

    kind: Literal["pid"]
    form: Literal["parallel", "standard"] = "parallel"
    kp: Coefficient | None = None
    ki: Coefficient | None = None
    kd: Coefficient | None = None
    ti: Positive | None = None
    td: NonNegative | None = None
    derivative: Derivative = Derivative()
    setpoint_weight: SetpointWeight = SetpointWeight()
    output_limits: Annotated[list[Finite], Field(min_length=2, max_length=2)] | None = None
    anti_windup: Literal["clamping", "back_calculation", "none"] = "clamping"
    tracking_time_constant: Positive | None = None
    sample_time: Positive | None = None
    tuning: Tuning | None = None

    @model_validator(mode="after")
    def _gains_match_form(self) -> Pid:
        if self.tuning is not None:
            given = [n for n in ("kp", "ki", "kd", "ti", "td") if getattr(self, n) is not None]
            if given:
                raise field_error(given[0], f"expected gains or tuning, got both ({given[0]} "
                                  f"and tuning)")
            return self._check_limits_and_weights()
        own, other = (("kp", "ki", "kd"), ("ti", "td"))
        if self.form == "standard":
            own, other = ("kp", "ti", "td"), ("ki", "kd")
        for name in other:
            if getattr(self, name) is not None:
                raise field_error(
                    name, f"expected the {self.form} form's gains ({', '.join(own)}), got {name}"
                )
        if self.kp is None:
            raise field_error("kp", "expected a proportional gain kp (or tuning), got none")
        return self._check_limits_and_weights()

    def _check_limits_and_weights(self) -> Pid:
        _check_output_limits(self.output_limits)
        c = self.setpoint_weight.c
        implied = 1.0 if self.derivative.on == "error" else 0.0
        if c is not None and c != implied:
            raise field_error(
                "setpoint_weight.c",
                f"expected c = {implied:g} with derivative.on = {self.derivative.on}, got {c:g}",
            )
        return self


def _check_output_limits(limits: list[float] | None, path: str = "output_limits") -> None:
    if limits is not None and not limits[0] < limits[1]:
        raise field_error(path, f"expected [min, max] with min < max, got {limits}")


class OpenLoop(StrictModel):
    """No feedback: the reference is the plant input (u = r), the open-loop step test."""

    kind: Literal["open_loop"]
    sample_time: Positive | None = None


Vector = list[Coefficient]
Matrix = list[list[Coefficient]]


def _listed(value: float | list) -> list:
    """A lone number is the 1×1 weight (MATLAB's lqr(A, B, Q, 0.1)): the list [value]."""
    return value if isinstance(value, list) else [value]


# A number is a 1x1 weight, a list the diagonal, a list of rows the matrix (Q, R, Qn, Rn).
Weight = Annotated[Coefficient | Annotated[Vector | Matrix, Field(min_length=1)],
                   AfterValidator(_listed)]
Limits = Annotated[list[Finite], Field(min_length=2, max_length=2)]


def _roots(values: list[float | list[float]]) -> list[complex]:
    return [complex(*v) if isinstance(v, list) else complex(v) for v in values]


def _check_conjugates(path: str, values: list[float | list[float]] | None) -> None:
    """Complex poles come with their conjugates, as in a zpk plant."""
    if values is None:
        return
    roots = _roots(values)
    for root in roots:
        if root.imag and roots.count(root.conjugate()) != roots.count(root):
            raise field_error(path, f"expected complex poles in conjugate pairs, got {root} "
                                    f"without {root.conjugate()}")


def _check_rectangular(path: str, value: list | None) -> None:
    if value and isinstance(value[0], list) and len({len(row) for row in value}) != 1:
        raise field_error(path, f"expected rows of equal length, got {value}")


def _check_symmetric(path: str, value: list | None) -> None:
    """A weight given as a matrix must be square and symmetric."""
    _check_rectangular(path, value)
    if not value or not isinstance(value[0], list):
        return
    n = len(value)
    if len(value[0]) != n:
        raise field_error(path, f"expected a square matrix, got {n}x{len(value[0])}")
    for i in range(n):
        for j in range(i):
            if value[i][j] != value[j][i]:
                raise field_error(path, f"expected a symmetric matrix, got {path}[{i}][{j}] = "
                                        f"{value[i][j]:g} and {path}[{j}][{i}] = {value[j][i]:g}")


def _as_matrix(value: list) -> list[list[float]]:
    """A weight as written (a list is the diagonal) as a list of rows."""
    if isinstance(value[0], list):
        return [[float(v) for v in row] for row in value]
    return [[float(v) if i == j else 0.0 for j, v in enumerate(value)]
            for i in range(len(value))]


# A pivot below this, relative to the largest entry, counts as zero.
_PIVOT_TOL = 1e-12


def _definiteness_defect(matrix: list[list[float]], strict: bool) -> str | None:
    """``"indefinite"`` or (``strict``) ``"singular"``; None when positive (semi)definite.

    Cholesky with complete (diagonal) pivoting, pure Python (the spec imports no
    numpy): a symmetric matrix is positive semidefinite exactly when every pivot, the
    largest diagonal entry left, is ≥ 0, and once it is 0 the rest is 0 too
    (Higham, *Accuracy and Stability of Numerical Algorithms*, 2002, §10.3).
    """
    a = [row[:] for row in matrix]
    n = len(a)
    tol = _PIVOT_TOL * n * max((abs(v) for row in a for v in row), default=0.0)
    left = list(range(n))
    while left:
        k = max(left, key=lambda i: a[i][i])
        pivot = a[k][k]
        if pivot <= tol:
            if pivot < -tol or any(abs(a[i][j]) > tol for i in left for j in left):
                return "indefinite"
            return "singular" if strict else None
        left.remove(k)
        for i in left:
            for j in left:
                a[i][j] -= a[i][k] * a[k][j] / pivot
    return None


def _check_definite(path: str, value: list | None, *, strict: bool) -> None:
    """A cost weight or covariance must be positive semidefinite (``strict``: definite).

    A list (the diagonal) names its offending entry; a matrix says whether it is
    indefinite or singular. Run after ``_check_symmetric``.
    """
    if not value:
        return
    want = "positive definite" if strict else "positive semidefinite"
    if not isinstance(value[0], list):
        bad = [v for v in value if v < 0 or (strict and v == 0)]
        if bad:
            sign = "> 0" if strict else "≥ 0"
            raise field_error(path, f"expected a diagonal with every entry {sign} ({path} must "
                                    f"be {want}), got {[float(v) for v in value]}")
        return
    defect = _definiteness_defect(_as_matrix(value), strict)
    if defect is not None:
        witness = {"indefinite": "< 0 for some x", "singular": "= 0 for some x ≠ 0"}[defect]
        raise field_error(path, f"expected a {want} matrix, got one that is {defect} "
                                f"(xᵀ·{path}·x {witness})")


class Luenberger(StrictModel):
    """Observer x̂' = A x̂ + B u + L (y − C x̂), run sampled on the measured outputs.

    Give ``poles`` (placed, L = place(Aᵀ, Cᵀ, poles)ᵀ), ``speedup`` (the controller's
    closed-loop poles times this factor) or the gain ``L`` (n × outputs). With both
    ``L`` and ``poles``, L is applied and ``poles`` are the ones it is meant to give: the
    design record prints the poles L really gives beside the L that gives ``poles``.
    ``x0_hat`` is the estimate at t = 0 (default: the operating point, x = 0).
    """

    kind: Literal["luenberger"]
    poles: list[Root] | None = None
    speedup: Annotated[float, Field(gt=0, le=1e6)] | None = None
    L: Matrix | None = None
    x0_hat: Vector | None = None

    @model_validator(mode="after")
    def _one_design(self) -> Luenberger:
        given = [n for n in ("poles", "speedup", "L") if getattr(self, n) is not None]
        if not given:
            raise field_error("kind", "expected poles, speedup or L for a luenberger observer, "
                                      "got none")
        if "speedup" in given and len(given) > 1:
            raise field_error("speedup", f"expected speedup alone, got it with {given[0]}")
        _check_conjugates("poles", self.poles)
        _check_rectangular("L", self.L)
        return self


class Kalman(StrictModel):
    """Steady-state discrete Kalman filter on the ZOH model at the sample time.

    ``Qn`` is the process-noise covariance on the states (G = I, n × n) and ``Rn`` the
    measurement-noise covariance (outputs × outputs), per sample; lists are diagonals.
    """

    kind: Literal["kalman"]
    Qn: Weight
    Rn: Weight
    x0_hat: Vector | None = None

    @model_validator(mode="after")
    def _symmetric(self) -> Kalman:
        _check_symmetric("Qn", self.Qn)
        _check_symmetric("Rn", self.Rn)
        _check_definite("Qn", self.Qn, strict=False)
        _check_definite("Rn", self.Rn, strict=True)
        return self


Observer = Annotated[Luenberger | Kalman, Field(discriminator="kind")]


class Linearize(StrictModel):
    """Where a design linearises a nonlinear plant: state ``x`` and input ``u``.

    Each is a list in the model's order or a map from name to value (a name left out
    takes its equilibrium value, and so does ``x`` or ``u`` left out). The gains are
    designed on the linearisation there and applied around it, u = u_eq − K (x − x_eq);
    the design notes say whether it is an equilibrium. Nonlinear plants only.
    """

    x: Vector | dict[str, Coefficient] = Field(default_factory=dict)
    u: Vector | dict[str, Coefficient] = Field(default_factory=dict)


class Gains(StrictModel):
    """The gains a design gave, as ``experiment.resolved.yaml`` records them.

    On input they pin the design: a run whose design no longer gives this K (and the
    observer's L, in the design's domain) within 1e-6 relative fails (exit 3).
    """

    K: Matrix
    L: Matrix | None = None


class _StateFeedbackBase(StrictModel):
    """What every state-feedback law shares: u = u_eq − K (x̂ − x_eq) + tracking term.

    ``design`` says whether gains are computed on (A, B) (continuous, applied by the
    sampled controller) or on the ZOH model at ``sample_time`` (discrete; poles are then
    z-plane poles). ``tracking``: ``nbar`` scales the reference by N̄, the inverse DC gain
    of the closed loop; ``integral`` augments the plant with ∫(r − y) (K = [Kx, Ki]);
    ``none`` is a regulator to the operating point (the reference is not used).
    Without ``observer`` the controller reads the plant state.
    """

    design: Literal["continuous", "discrete"] = "continuous"
    tracking: Literal["nbar", "integral", "none"] = "none"
    sample_time: Positive | None = None
    observer: Observer | None = None
    output_limits: Limits | None = None
    linearize: Linearize | None = None
    gains: Gains | None = None


class Lqr(_StateFeedbackBase):
    """Linear-quadratic regulator: minimise ∫ xᵀQx + uᵀRu + 2xᵀNu (or its sum, discrete)."""

    kind: Literal["lqr"]
    Q: Weight
    R: Weight
    N: Matrix | None = None

    @model_validator(mode="after")
    def _weights(self) -> Lqr:
        _check_symmetric("Q", self.Q)
        _check_symmetric("R", self.R)
        _check_rectangular("N", self.N)
        _check_definite("Q", self.Q, strict=False)
        _check_definite("R", self.R, strict=True)
        _check_cost(self.Q, self.R, self.N)
        _check_output_limits(self.output_limits)
        return self


def _check_cost(Q: list, R: list, N: list | None) -> None:
    """With a cross term the stage cost [x; u]ᵀ[[Q, N], [Nᵀ, R]][x; u] must be ≥ 0 (MATLAB's
    ``lqr`` asks Q − N R⁻¹ Nᵀ ⪰ 0, the same for R ≻ 0). Sizes that do not fit are left
    to the size check against the plant."""
    if N is None:
        return
    q, r = _as_matrix(Q), _as_matrix(R)
    if len(N) != len(q) or any(len(row) != len(r) for row in N):
        return
    n = [[float(v) for v in row] for row in N]
    joint = [q[i] + n[i] for i in range(len(q))]
    joint += [[n[i][j] for i in range(len(q))] + r[j] for j in range(len(r))]
    if _definiteness_defect(joint, strict=False) is not None:
        raise field_error("N", "expected a cross term that keeps the cost [[Q, N], [Nᵀ, R]] "
                               "positive semidefinite (Q − N R⁻¹ Nᵀ ⪰ 0), got one that makes "
                               "it indefinite")


class StateFeedback(_StateFeedbackBase):
    """u = −K x by pole placement (``poles``) or a given gain ``K`` (inputs × states)."""

    kind: Literal["state_feedback"]
    poles: list[Root] | None = None
    K: Matrix | None = None

    @model_validator(mode="after")
    def _one_gain(self) -> StateFeedback:
        if (self.poles is None) == (self.K is None):
            given = "both" if self.poles is not None else "neither"
            raise field_error("poles", f"expected poles or K, got {given}")
        _check_conjugates("poles", self.poles)
        _check_rectangular("K", self.K)
        _check_output_limits(self.output_limits)
        return self


def _matrix_shape(value: list) -> tuple[int, int]:
    """(rows, columns) of a matrix; a list counts as the diagonal (square)."""
    if value and isinstance(value[0], list):
        return len(value), len(value[0])
    return len(value), len(value)


def _expect_shape(path: str, value: list | None, rows: int, columns: int, what: str) -> None:
    if value is None:
        return
    shape = _matrix_shape(value)
    if not isinstance(value[0], list) and rows != columns:
        raise field_error(path, f"expected a {rows}x{columns} matrix ({what}), got a list")
    if shape != (rows, columns):
        raise field_error(path, f"expected a {rows}x{columns} matrix ({what}), got "
                                f"{shape[0]}x{shape[1]}")


def _expect_length(path: str, value: list | dict | None, size: int, what: str) -> None:
    if isinstance(value, list) and len(value) != size:
        raise field_error(path, f"expected {size} entries ({what}), got {len(value)}")


def check_state_feedback_sizes(controller: Lqr | StateFeedback, n_states: int, n_inputs: int,
                               n_outputs: int) -> None:
    """Every matrix of a state-feedback spec against the plant's sizes (paths from the root).

    With ``tracking: integral`` the designed state is [x; ∫(r − y)]: Q, N, K and the
    poles count ``n_states + n_outputs``.
    """
    n, m, p = n_states, n_inputs, n_outputs
    n_design = n + p if controller.tracking == "integral" else n
    design = ("states + outputs, tracking: integral" if n_design != n else "states")
    if controller.tracking == "nbar" and m != p:
        raise field_error("controller.tracking", f"expected as many outputs as inputs for "
                                                 f"nbar (a square DC gain), got {p} outputs and "
                                                 f"{m} inputs; use integral or none")
    if isinstance(controller, Lqr):
        _expect_shape("controller.Q", controller.Q, n_design, n_design, design)
        _expect_shape("controller.R", controller.R, m, m, "inputs")
        _expect_shape("controller.N", controller.N, n_design, m, f"{design} x inputs")
    else:
        _expect_shape("controller.K", controller.K, m, n_design, f"inputs x {design}")
        _expect_length("controller.poles", controller.poles, n_design, f"one per {design}")
    if controller.linearize is not None:
        _expect_length("controller.linearize.x", controller.linearize.x, n, "one per state")
        _expect_length("controller.linearize.u", controller.linearize.u, m, "one per input")
    observer = controller.observer
    if isinstance(observer, Luenberger) and observer.speedup is not None and n_design != n:
        raise field_error("controller.observer.speedup", f"expected observer poles with "
                          f"tracking: integral ({n_design} controller poles for {n} observer "
                          f"poles), got speedup")
    if isinstance(observer, Luenberger):
        _expect_length("controller.observer.poles", observer.poles, n, "one per state")
        _expect_shape("controller.observer.L", observer.L, n, p, "states x outputs")
    elif isinstance(observer, Kalman):
        _expect_shape("controller.observer.Qn", observer.Qn, n, n, "states")
        _expect_shape("controller.observer.Rn", observer.Rn, p, p, "outputs")
    if observer is not None:
        _expect_length("controller.observer.x0_hat", observer.x0_hat, n, "one per state")


MPC_SOLVERS = ("osqp", "clarabel")
# An optional bound per entry: null leaves that entry unbounded.
OptionalBounds = Annotated[list[Finite | None], Field(min_length=1)]
# [lo, hi] for every input, or one [lo, hi] per input.
InputLimits = Limits | Annotated[list[Limits], Field(min_length=1)]


class MpcBounds(StrictModel):
    """Lower and upper bounds per entry (states or outputs); null or omitted: none."""

    min: OptionalBounds | None = None
    max: OptionalBounds | None = None

    @model_validator(mode="after")
    def _ordered(self) -> MpcBounds:
        if self.min is None and self.max is None:
            raise field_error("min", "expected min and/or max, got neither")
        if self.min is not None and self.max is not None:
            if len(self.min) != len(self.max):
                raise field_error("max", f"expected {len(self.min)} entries (as many as "
                                         f"min), got {len(self.max)}")
            for index, (low, high) in enumerate(zip(self.min, self.max, strict=True)):
                if low is not None and high is not None and low > high:
                    raise field_error(f"min.{index}", f"expected min <= max ({high:g}), "
                                                      f"got {low:g}")
        return self


def _check_limit_pairs(path: str, value: list | None) -> None:
    pairs = [] if value is None else (value if isinstance(value[0], list) else [value])
    for index, (low, high) in enumerate(pairs):
        where = path if len(pairs) == 1 and not isinstance(value[0], list) else f"{path}.{index}"
        if not low <= high:
            raise field_error(where, f"expected [min, max] with min <= max, got "
                                     f"[{low:g}, {high:g}]")


class MpcConstraints(StrictModel):
    """Constraints of the plan: ``u`` on u_0…u_{N−1}, ``du`` on u_k − u_{k−1} (u_{−1} the
    input applied at the last sample), ``x`` on x_1…x_N, ``y`` on y_1…y_N (= C x_k).

    ``u`` and ``du`` are [min, max] for every input or one pair per input; ``x`` and
    ``y`` give ``min`` and ``max`` lists (null for an unbounded entry). Absolute values,
    in the plant's units.
    """

    u: InputLimits | None = None
    du: InputLimits | None = None
    x: MpcBounds | None = None
    y: MpcBounds | None = None

    @model_validator(mode="after")
    def _pairs(self) -> MpcConstraints:
        _check_limit_pairs("u", self.u)
        _check_limit_pairs("du", self.du)
        return self


class MpcSoft(StrictModel):
    """Slack weights w of soft constraints (a violation ε ≥ 0 costs w·(ε + ε²) per entry
    and stage); a constraint not named here is hard. Input bounds ``u`` are the
    actuator's and always hard."""

    du: Positive | None = None
    x: Positive | None = None
    y: Positive | None = None


def _check_predictive_weights(controller: Mpc | Nmpc) -> None:
    """Q, R and a terminal-cost matrix symmetric; Q and the terminal cost positive
    semidefinite, R positive definite (else the QP or NLP is not convex at the optimum)."""
    _check_symmetric("Q", controller.Q)
    _check_symmetric("R", controller.R)
    _check_definite("Q", controller.Q, strict=False)
    _check_definite("R", controller.R, strict=True)
    if not isinstance(controller.terminal_cost, str):
        _check_symmetric("terminal_cost", controller.terminal_cost)
        _check_definite("terminal_cost", controller.terminal_cost, strict=False)


def _expect_predictive_weight_shapes(controller: Mpc | Nmpc, n: int, m: int) -> None:
    """Q and a terminal-cost matrix n×n (states), R m×m (inputs); paths from the root."""
    _expect_shape("controller.Q", controller.Q, n, n, "states")
    _expect_shape("controller.R", controller.R, m, m, "inputs")
    if not isinstance(controller.terminal_cost, str):
        _expect_shape("controller.terminal_cost", controller.terminal_cost, n, n, "states")


class Mpc(StrictModel):
    """Linear model predictive control on the plant's (ZOH-sampled) linear model.

    Every sample, from the measured state x_0, minimise
    Σ_{k=0}^{N−1} (x_k − x_s,k)ᵀ Q (x_k − x_s,k) + (u_k − u_s,k)ᵀ R (u_k − u_s,k)
    + (x_N − x_s,N)ᵀ P (x_N − x_s,N) over u_0…u_{N−1} subject to the model and
    ``constraints``, apply u_0. (x_s,k, u_s,k) is the steady state where the output
    equals the reference previewed at sample k (zero reference, zero operating point:
    the regulator of DESIGN.md). ``control_horizon`` Nc < N holds u_k = u_{Nc−1} for
    k >= Nc. ``terminal_cost``: ``dare`` (P of the discrete Riccati equation: without
    active constraints the law is the LQR's), ``none`` (P = 0) or a matrix.
    ``offset_free`` estimates a constant input disturbance d from the measured state
    (x_k − A x_{k−1} − B u_{k−1}, deadbeat) and plans with it, so a constant load leaves
    no steady-state error. ``backend``: ``qp`` (the QP's matrices built once, the solver
    called directly with updated vectors and warm start) or ``cvxpy`` (the same problem
    as a parameterised DPP problem, solved through cvxpy each sample). ``on_infeasible``:
    ``fail`` (exit 3 naming the conflicting constraints), ``hold`` (apply the previous
    plan's next input; the operating point's input before any plan) or ``soften``
    (solve again with the state, output and rate constraints soft; should the solver fail
    on that, the step is held and counted as failed).
    """

    kind: Literal["mpc"]
    horizon: Annotated[int, Field(ge=1, le=500)]
    control_horizon: Annotated[int, Field(ge=1, le=500)] | None = None
    Q: Weight
    R: Weight
    terminal_cost: Literal["dare", "none"] | Matrix = "dare"
    constraints: MpcConstraints = MpcConstraints()
    soft: MpcSoft = MpcSoft()
    solver: Literal[MPC_SOLVERS] = "osqp"  # type: ignore[valid-type]
    backend: Literal["qp", "cvxpy"] = "qp"
    on_infeasible: Literal["fail", "hold", "soften"] = "fail"
    offset_free: bool = False
    sample_time: Positive | None = None

    @model_validator(mode="after")
    def _consistent(self) -> Mpc:
        _check_predictive_weights(self)
        if self.control_horizon is not None and self.control_horizon > self.horizon:
            raise field_error("control_horizon", f"expected at most the horizon "
                                                 f"({self.horizon}), got {self.control_horizon}")
        for name in ("du", "x", "y"):
            if getattr(self.soft, name) is not None and getattr(self.constraints, name) is None:
                raise field_error(f"soft.{name}", f"expected a constraint on {name} to soften "
                                                  f"(constraints.{name}), got none")
        return self


def check_mpc_sizes(controller: Mpc, n_states: int, n_inputs: int, n_outputs: int) -> None:
    """Weights and constraints of an MPC spec against the plant's sizes (root paths)."""
    n, m, p = n_states, n_inputs, n_outputs
    _expect_predictive_weight_shapes(controller, n, m)
    constraints = controller.constraints
    for name in ("u", "du"):
        value = getattr(constraints, name)
        if value is not None and isinstance(value[0], list):
            _expect_length(f"controller.constraints.{name}", value, m, "one [min, max] per input")
    for name, size, what in (("x", n, "one per state"), ("y", p, "one per output")):
        bounds = getattr(constraints, name)
        if bounds is not None:
            _expect_length(f"controller.constraints.{name}.min", bounds.min, size, what)
            _expect_length(f"controller.constraints.{name}.max", bounds.max, size, what)


class NmpcConstraints(StrictModel):
    """Hard constraints of the predicted trajectory.

    ``u``: [min, max] of every input; ``du``: [min, max] of the change of every input
    from one sample to the next, u_k − u_{k−1} (per sample, not per second; the first
    against the input applied last); ``x``: per-state bounds on x_1 … x_N (x_0 is the
    measured state), in the model's state order.
    """

    u: Limits | None = None
    du: Limits | None = None
    x: MpcBounds | None = None

    @model_validator(mode="after")
    def _ordered(self) -> NmpcConstraints:
        _check_output_limits(self.u, "u")
        _check_output_limits(self.du, "du")
        return self


class Nmpc(StrictModel):
    """Nonlinear MPC on the plant's own expressions (CasADi), solved every sample.

    Minimises Σ_{k=0}^{N−1} (x_k − x_ref,k)ᵀQ(x_k − x_ref,k) + (u_k − u_eq)ᵀR(u_k − u_eq)
    + (x_N − x_ref,N)ᵀP(x_N − x_ref,N) subject to the dynamics and the constraints.
    ``transcription: multiple_shooting``: x_{k+1} = F(x_k, u_k), F being
    ``integrator_substeps`` RK4 steps over ``sample_time`` (the plant's integrator;
    default: the steps the simulation takes per sample); ``collocation``: Radau
    collocation of degree 3 on the model's f, one element per sample.
    x_ref is the plant's equilibrium, except for a state that is an output (an output
    whose expression is the state's name): its target is that output's reference
    channel, previewed over the horizon (r at t + k·sample_time).
    ``terminal_cost``: ``dare`` (P of the discrete Riccati equation of the one-sample
    model linearised at the equilibrium), ``none``, or a matrix;
    ``terminal_constraint: true`` adds x_N = x_ref,N. ``solver``: IPOPT (exact Hessian)
    or CasADi's SQP (``sqpmethod``, the fast path: the Gauss-Newton Hessian of the
    quadratic cost, as real-time NMPC codes use; same solution, other path) with the QP
    solver ``qp_solver``: ``qrqp`` (fast; with many active Δu or state bounds its QPs
    can fail, and the SQP with them) or ``qpoases`` (robust, slower, and it prints its
    licence banner once per process). A solve that does not succeed (infeasible,
    iteration limit) ends the run with exit 3 under ``on_infeasible: fail``; ``hold``
    applies the previous plan's next input and counts the step.
    """

    kind: Literal["nmpc"]
    horizon: Annotated[int, Field(ge=1, le=1000)] = 10
    Q: Weight
    R: Weight
    terminal_cost: Literal["dare", "none"] | Matrix = "dare"
    terminal_constraint: bool = False
    constraints: NmpcConstraints = NmpcConstraints()
    transcription: Literal["multiple_shooting", "collocation"] = "multiple_shooting"
    integrator_substeps: Annotated[int, Field(ge=1, le=1000)] | None = None
    solver: Literal["ipopt", "sqpmethod"] = "ipopt"
    qp_solver: Literal["qrqp", "qpoases"] = "qrqp"
    max_iterations: Annotated[int, Field(ge=1, le=100_000)] = 100
    on_infeasible: Literal["fail", "hold"] = "fail"
    sample_time: Positive | None = None

    @model_validator(mode="after")
    def _weights(self) -> Nmpc:
        _check_predictive_weights(self)
        if self.transcription == "collocation" and self.integrator_substeps is not None:
            raise field_error("integrator_substeps", "expected no integrator_substeps with "
                              "transcription: collocation (it has no RK4 steps), got "
                              f"{self.integrator_substeps}")
        return self


def check_nmpc_sizes(controller: Nmpc, n_states: int, n_inputs: int) -> None:
    """Weights and bounds of an NMPC spec against the plant's sizes (paths from the root).

    A terminal constraint fixes all n states at x_N with N·m free inputs: fewer inputs
    than states cannot meet it in general (the N-step reachability matrix [B, AB, …,
    A^(N−1)B] of the linearisation has N·m columns, rank n needs n of them)."""
    _expect_predictive_weight_shapes(controller, n_states, n_inputs)
    if controller.terminal_constraint and controller.horizon * n_inputs < n_states:
        least = -(-n_states // n_inputs)
        raise field_error("controller.horizon", f"expected at least {least} samples with "
                          f"terminal_constraint: true (horizon × {n_inputs} input(s) must "
                          f"reach the {n_states} states), got {controller.horizon}")
    bounds = controller.constraints.x
    if bounds is not None:
        _expect_length("controller.constraints.x.min", bounds.min, n_states, "one per state")
        _expect_length("controller.constraints.x.max", bounds.max, n_states, "one per state")


Controller = Annotated[Pid | OpenLoop | Lqr | StateFeedback | Mpc | Nmpc | Hinf,
                       Field(discriminator="kind")]
