"""The loop contract, checked the same way for every controller family."""

import math

import numpy as np
import pytest

from ctrlrun.controllers import OpenLoopController, PidController
from ctrlrun.controllers.hinf import hinf_controller
from ctrlrun.controllers.mpc import mpc_controller
from ctrlrun.controllers.relay import RelayController
from ctrlrun.controllers.state_feedback import state_feedback_controller
from ctrlrun.plants.discretize import discretize
from ctrlrun.plants.linear import from_transfer_function
from ctrlrun.sim.engine import simulate
from ctrlrun.sim.ops import NUMPY
from ctrlrun.sim.signals import SampledSignals
from ctrlrun.spec.controllers import Kalman, Lqr, Luenberger, Mpc, MpcConstraints, StateFeedback
from ctrlrun.spec.hinf import Hinf

# The state-feedback families are designed on the contract's plant 1/(s² + s + 1) without
# its dead time (the realisation has 2 states).
_DESIGN_PLANT = from_transfer_function([1.0], [1.0, 1.0, 1.0])
_N_PLANT_STATES = 2

FAMILIES = {
    "pid": PidController(2.0, 1.0, 0.3, 1.0, 0.0, 0.02, -3.0, 3.0, "clamping", 1.0, 0.02),
    "pid-back-calculation": PidController(2.0, 1.0, 0.0, 0.5, 0.0, 0.0, -1.0, 1.0,
                                          "back_calculation", 0.5, 0.02),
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
    "hinf-limits": hinf_controller(
        Hinf(kind="hinf", weights={"W1": {"num": [0.5, 1.0], "den": [1.0, 0.001]},
                                   "W2": {"num": [0.1], "den": [1.0]}},
             output_limits=[-2.0, 2.0]), _DESIGN_PLANT, 0.02),
}


@pytest.fixture(params=list(FAMILIES), ids=list(FAMILIES))
def controller(request):
    return FAMILIES[request.param]


def _signals(n: int, dt: float) -> SampledSignals:
    t = np.arange(n) * dt
    return SampledSignals(t=t, r=np.ones((1, n)), d_in=np.zeros((1, n)),
                          d_out=np.zeros((1, n)), noise=np.zeros((1, n)), r_before=np.zeros(1))


def _measurement_size(controller) -> int:
    """y, or [y; x] for a controller that reads the plant state."""
    return 1 + (_N_PLANT_STATES if controller.measures_state else 0)


def test_contract_step_shapes(controller):
    measured = np.zeros(_measurement_size(controller))
    z0 = controller.initial_state(np.zeros(1), measured)
    assert z0.shape == (controller.n_states,)
    z1, u, internals = controller.step(z0, np.ones(1), measured, NUMPY)
    assert np.shape(z1) == (controller.n_states,)
    assert np.shape(u) == (1,)
    assert np.shape(internals) == (len(controller.internal_names),)
    for name in controller.parameters:
        assert isinstance(getattr(controller, name), float)


def test_contract_compiled_and_python_paths_agree(controller):
    # Reference: the same controller stepped from Python with NumPy (general path).
    plant = from_transfer_function([1.0], [1.0, 1.0, 1.0], 0.03)
    sampled, signals = discretize(plant, 0.005), _signals(1200, 0.005)
    if not controller.traceable:
        # A family that calls a solver runs the Python loop, whatever is asked; twice the
        # same run gives the same loop (its mutable solver state is reset by initial_state).
        first = simulate(sampled, plant.x0, controller, signals, backend="auto")
        again = simulate(sampled, plant.x0, controller, signals, backend="auto")
        assert first.backend == again.backend == "python"
        np.testing.assert_allclose(first.u, again.u, rtol=0, atol=1e-12)
        return
    compiled = simulate(sampled, plant.x0, controller, signals, backend="compiled")
    python = simulate(sampled, plant.x0, controller, signals, backend="python")
    np.testing.assert_allclose(compiled.y, python.y, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(compiled.u, python.u, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(compiled.internals, python.internals, rtol=1e-10, atol=1e-12)


def test_contract_linear_law_has_consistent_sizes(controller):
    try:
        A, B, C, D = controller.feedback_state_space()
    except TypeError:
        assert isinstance(controller, RelayController)  # analysed by describing function
        return
    n, size = A.shape[0], _measurement_size(controller)
    assert B.shape == (n, size)
    assert C.shape == (1, n)
    assert D.shape == (1, size)
    assert all(math.isfinite(v) for v in np.concatenate([A.ravel(), B.ravel(), C.ravel(),
                                                        D.ravel()]))
