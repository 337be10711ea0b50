"""The loop contract, checked the same way for every controller family."""

import math

import numpy as np
import pytest

from ctrlrun.analysis.nonlinear_law import has_linear_law
from ctrlrun.controllers import ComputedTorqueController, OpenLoopController, PidController
from ctrlrun.controllers.cascade import CascadeController, CascadeLoop
from ctrlrun.controllers.gain_schedule import gain_schedule_controller
from ctrlrun.controllers.hinf import hinf_controller
from ctrlrun.controllers.mpc import mpc_controller
from ctrlrun.controllers.mrac import MracController
from ctrlrun.controllers.relay import RelayController
from ctrlrun.controllers.sliding_mode import SlidingModeController
from ctrlrun.controllers.state_feedback import state_feedback_controller
from ctrlrun.plants.discretize import discretize
from ctrlrun.plants.linear import from_transfer_function
from ctrlrun.plants.nonlinear import SampledNonlinearPlant
from ctrlrun.plants.nonlinear_library import library_model
from ctrlrun.sim.engine import simulate
from ctrlrun.sim.ops import NUMPY
from ctrlrun.sim.signals import SampledSignals
from ctrlrun.spec.controllers import Kalman, Lqr, Luenberger, Mpc, MpcConstraints, StateFeedback
from ctrlrun.spec.gain_schedule import GainSchedule
from ctrlrun.spec.hinf import Hinf
from ctrlrun.spec.plants import TwoLinkArm

# The state-feedback families are designed on the contract's plant 1/(s² + s + 1) without
# its dead time (the realisation has 2 states).
_DESIGN_PLANT = from_transfer_function([1.0], [1.0, 1.0, 1.0])
_N_PLANT_STATES = 2
# A family whose law is of one plant keeps the contract on that plant (the two-link arm).
_ARM = library_model(TwoLinkArm(kind="library", model="two_link_arm"))

FAMILIES = {
    "pid": PidController(2.0, 1.0, 0.3, 1.0, 0.0, 0.02, -3.0, 3.0, "clamping", 1.0, 0.02),
    "pid-back-calculation": PidController(2.0, 1.0, 0.0, 0.5, 0.0, 0.0, -1.0, 1.0,
                                          "back_calculation", 0.5, 0.02),
    "gain_schedule-on-output": gain_schedule_controller(
        GainSchedule(kind="gain_schedule", variable="y", output_limits=[-3.0, 3.0],
                     points=[{"at": 0.0, "kp": 2.0, "ki": 1.0, "kd": 0.3},
                             {"at": 0.8, "kp": 0.5, "ki": 0.4, "kd": 0.1}]),
        0.02, "output", 0.0),
    "cascade-one-rate": CascadeController((  # outer on y, inner on x2 of [y; x1; x2]
        CascadeLoop("outer", 0, 1, PidController(1.0, 0.5, 0.1, 1.0, 0.0, 0.02, -2.0, 2.0,
                                                 "clamping", 1.0, 0.02)),
        CascadeLoop("inner", 2, 1, PidController(0.5, 0.0, 0.0, 1.0, 0.0, 0.0, -3.0, 3.0,
                                                 "clamping", 1.0, 0.02))), 0.02, 3),
    "open_loop": OpenLoopController(0.02),
    "relay": RelayController(1.0, 0.05, 0.02),
    "lqr": state_feedback_controller(Lqr(kind="lqr", Q=[1.0, 1.0], R=[1.0], tracking="nbar"),
                                     _DESIGN_PLANT, 0.02),
    "lqr-kalman-limits": state_feedback_controller(
        Lqr(kind="lqr", Q=[1.0, 1.0], R=[1.0], output_limits=[-1.0, 1.0],
            observer=Kalman(kind="kalman", Qn=[1e-3, 1e-3], Rn=[1e-2])), _DESIGN_PLANT, 0.02),
    "state_feedback-integral-luenberger": state_feedback_controller(
        StateFeedback(kind="state_feedback", poles=[-2.0, -2.5, -3.0], tracking="integral",
                      observer=Luenberger(kind="luenberger", poles=[-8.0, -9.0])),
        _DESIGN_PLANT, 0.02),
    "state_feedback-discrete-integral": state_feedback_controller(
        StateFeedback(kind="state_feedback", poles=[0.9, 0.92, 0.94], tracking="integral",
                      design="discrete"), _DESIGN_PLANT, 0.02),
    "mpc-constrained-offset-free": mpc_controller(
        Mpc(kind="mpc", horizon=10, Q=[1.0, 1.0], R=[1.0], offset_free=True,
            constraints=MpcConstraints(u=[-1.0, 1.0], du=[-0.5, 0.5])), _DESIGN_PLANT, 0.02),
    "computed_torque": ComputedTorqueController((100.0, 100.0), (20.0, 20.0), _ARM.params, (),
                                                _ARM.x_eq, 0.02),
    "mrac-lyapunov-with-V": MracController(-2.0, 2.0, 5.0, 3.0, "lyapunov", 1.0, 0.1, -0.2, 0.02,
                                           theta_star=2.0, k_star=-1.0, b_abs=1.0),
    "mrac-mit": MracController(-2.0, 2.0, 5.0, 3.0, "mit", 1.0, 0.0, 0.0, 0.02),
    "sliding_mode-sat": SlidingModeController(3.0, 2.0, 0.1, "sat", "-x^3 - x_dot", "1 + x^2",
                                              0.02),
    "sliding_mode-sign": SlidingModeController(3.0, 2.0, 0.1, "sign", "-x", "2", 0.02),
    "hinf-limits": hinf_controller(
        Hinf(kind="hinf", weights={"W1": {"num": [0.5, 1.0], "den": [1.0, 0.001]},
                                   "W2": {"num": [0.1], "den": [1.0]}},
             output_limits=[-2.0, 2.0]), _DESIGN_PLANT, 0.02),
}
# (sampled plant, x0, inputs, outputs, states) of the families not on the SISO plant.
_OWN_PLANTS = {ComputedTorqueController: (SampledNonlinearPlant(_ARM.dynamics(), 0.005),
                                          np.array(_ARM.x0), 2, 2, 4)}


@pytest.fixture(params=list(FAMILIES), ids=list(FAMILIES))
def controller(request):
    return FAMILIES[request.param]


def _loop(controller) -> tuple:
    """(sampled plant, x0, inputs, outputs, states) the contract runs ``controller`` on."""
    plant = from_transfer_function([1.0], [1.0, 1.0, 1.0], 0.03)
    siso = (discretize(plant, 0.005), plant.x0, 1, 1, _N_PLANT_STATES)
    return _OWN_PLANTS.get(type(controller), siso)


def _signals(n: int, dt: float, n_inputs: int = 1, n_outputs: int = 1) -> SampledSignals:
    t = np.arange(n) * dt
    return SampledSignals(t=t, r=np.ones((n_outputs, n)), d_in=np.zeros((n_inputs, n)),
                          d_out=np.zeros((n_outputs, n)), noise=np.zeros((n_outputs, n)),
                          r_before=np.zeros(n_outputs))


def _measurement_size(controller) -> int:
    """y, or [y; x] for a controller that reads the plant state."""
    _, _, _, n_outputs, n_states = _loop(controller)
    return n_outputs + (n_states if controller.measures_state else 0)


def _reference_size(controller) -> int:
    """r, or [r; ṙ; r̈] for a controller with feed-forward."""
    n_outputs = _loop(controller)[3]
    return n_outputs * (3 if getattr(controller, "reads_reference_derivatives", False) else 1)


def test_contract_step_shapes(controller):
    measured = np.zeros(_measurement_size(controller))
    references = _reference_size(controller)
    z0 = controller.initial_state(np.zeros(references), measured)
    assert z0.shape == (controller.n_states,)
    z1, u, internals = controller.step(z0, np.ones(references), measured, NUMPY)
    assert np.shape(z1) == (controller.n_states,)
    assert np.shape(u) == (_loop(controller)[2],)
    assert np.shape(internals) == (len(controller.internal_names),)
    for name in controller.parameters:
        assert isinstance(getattr(controller, name), float)


def test_contract_compiled_and_python_paths_agree(controller):
    # Reference: the same controller stepped from Python with NumPy (general path).
    sampled, x0, n_inputs, n_outputs, _ = _loop(controller)
    signals = _signals(1200, 0.005, n_inputs, n_outputs)
    if not controller.traceable:
        # A family that calls a solver runs the Python loop, whatever is asked; twice the
        # same run gives the same loop (its mutable solver state is reset by initial_state).
        first = simulate(sampled, x0, controller, signals, backend="auto")
        again = simulate(sampled, x0, controller, signals, backend="auto")
        assert first.backend == again.backend == "python"
        np.testing.assert_allclose(first.u, again.u, rtol=0, atol=1e-12)
        return
    compiled = simulate(sampled, x0, controller, signals, backend="compiled")
    python = simulate(sampled, x0, controller, signals, backend="python")
    np.testing.assert_allclose(compiled.y, python.y, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(compiled.u, python.u, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(compiled.internals, python.internals, rtol=1e-10, atol=1e-12)


def test_contract_linear_law_has_consistent_sizes(controller):
    try:
        A, B, C, D = controller.feedback_state_space()
    except TypeError:
        # A relay is analysed by its describing function, MRAC and sliding mode by their
        # stability arguments (Lyapunov function, reaching condition).
        assert isinstance(controller, RelayController) or not has_linear_law(controller)
        return
    n, size, n_inputs = A.shape[0], _measurement_size(controller), _loop(controller)[2]
    assert B.shape == (n, size)
    assert C.shape == (n_inputs, n)
    assert D.shape == (n_inputs, size)
    assert all(math.isfinite(v) for v in np.concatenate([A.ravel(), B.ravel(), C.ravel(),
                                                        D.ravel()]))
