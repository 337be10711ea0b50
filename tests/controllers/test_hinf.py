"""The ``hinf`` family: mixed-sensitivity synthesis, Tustin, the loop as it runs.

References: python-control 0.10.2's ``mixsyn`` called here on the same plant and
weights (γ, and K by its frequency response: state coordinates may differ), its
``sample_system(K, h, "tustin")`` for the discrete law, and the closed-loop poles of
``feedback(Kd·G_zoh)`` with G_zoh from ``sample_system(G, h, "zoh")``, all built apart
from ctrlrun's own sampling and analysis.
"""

import math
import textwrap
import warnings

import control
import numpy as np
import pytest
from typer.testing import CliRunner

from ctrlrun.analysis.loops import analyze_loops
from ctrlrun.cli import app
from ctrlrun.controllers.hinf import hinf_controller
from ctrlrun.errors import HinfSynthesisError
from ctrlrun.plants.linear import from_transfer_function
from ctrlrun.spec.hinf import Hinf

# experiments/hinf_mass_spring_damper.yaml: G = 1/(s² + 0.5 s + 2)
MSD = ([1.0], [1.0, 0.5, 2.0])
WEIGHTS = {"W1": {"num": [0.5, 3.0], "den": [1.0, 0.003]}, "W2": {"num": [0.1], "den": [1.0]},
           "W3": {"num": [1.0, 15.0], "den": [0.1, 30.0]}}
H = 0.001


def _spec(weights=WEIGHTS, **extra):
    return Hinf(kind="hinf", weights=weights, **extra)


def _mixsyn(num, den, weights=WEIGHTS):
    """python-control's own synthesis: (γ, K)."""
    tf = {name: control.tf(w["num"], w["den"]) for name, w in weights.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        k, _, (gamma, _) = control.mixsyn(control.tf(num, den), tf.get("W1"), tf.get("W2"),
                                          tf.get("W3"))
    return gamma, k


def _law_response(controller, omega):
    """Our discrete law's K(e^{jωh}) from its [[Ad, Bd], [Cd, Dd]]."""
    n = controller.n_states
    law = controller.law
    z = np.exp(1j * omega * controller.sample_time)
    return np.array([(law[n:, :n] @ np.linalg.solve(zk * np.eye(n) - law[:n, :n], law[:n, n:])
                      + law[n:, n:])[0, 0] for zk in z])


def _sampled_closed_loop_poles(k, num, den, h):
    """Poles of Kd·G_zoh/(1 + Kd·G_zoh), built by python-control."""
    kd = control.sample_system(k, h, "tustin")
    gd = control.sample_system(control.tf(num, den), h, "zoh")
    return control.poles(control.feedback(control.ss(kd) * control.ss(gd), 1))


@pytest.fixture(scope="module")
def msd():
    """(our controller, python-control's γ, its K) for the mass-spring-damper."""
    return (hinf_controller(_spec(), from_transfer_function(*MSD), H), *_mixsyn(*MSD))


def test_gamma_and_controller_equal_mixsyn(msd):
    controller, gamma, k = msd
    assert controller.synthesis.gamma == pytest.approx(gamma, rel=1e-9)
    # K(e^{jωh}) against python-control's Tustin of its K, up to the Nyquist frequency:
    # equal to 1e-4 (the residualised 2e8 rad/s mode changes |K| by ~1e-5 there).
    omega = np.geomspace(1e-4, 0.9 * math.pi / H, 300)
    reference = control.sample_system(k, H, "tustin")(np.exp(1j * omega * H))
    np.testing.assert_allclose(_law_response(controller, omega), reference, rtol=1e-4)
    assert controller.synthesis.residualised  # the near-optimal fast mode went
    assert controller.n_states == k.nstates - len(controller.synthesis.residualised)


def test_sampled_closed_loop_is_stable(msd):
    """ctrlrun's sampled loop (as run) against python-control's Kd·G_zoh: the same
    closed-loop poles but the residualised one (Tustin puts it at z ≈ −1), all inside
    the unit circle."""
    controller, _, k = msd
    loops = analyze_loops(from_transfer_function(*MSD), controller, True)
    ours = np.sort_complex(loops.sampled.closed_loop_poles)
    reference = _sampled_closed_loop_poles(k, *MSD, H)
    reference = np.sort_complex(reference[np.abs(reference + 1.0) > 1e-3])
    np.testing.assert_allclose(ours, reference, rtol=1e-6, atol=1e-9)
    assert loops.sampled.stable and np.max(np.abs(reference)) < 1.0


def test_lightly_damped_plant_poles_stay_closed_loop_poles(msd):
    """The known weakness of S/KS/T designs: K cancels the stable plant poles, so they
    remain poles of the loop (and of the load-disturbance response). Closed form:
    s = −b/(2m) ± j·sqrt(k/m − (b/(2m))²) = −0.25 ± 1.3919j for m = 1, b = 0.5, k = 2."""
    controller, _, _ = msd
    loops = analyze_loops(from_transfer_function(*MSD), controller, True)
    s = np.log(loops.sampled.closed_loop_poles.astype(complex)) / H
    plant_pole = complex(-0.25, math.sqrt(2.0 - 0.25**2))
    assert np.min(np.abs(s - plant_pole)) < 1e-4


def test_integrator_is_shifted_into_the_left_half_plane():
    """G = 1/(s(s + 1)): SB10AD admits no pole at 0, so it is moved to −ε (ε = 1e-3) for
    the synthesis; γ and K then equal mixsyn on 1/((s + ε)(s + 1)), and the loop with
    the true integrator is stable."""
    plant = ([1.0], [1.0, 1.0, 0.0])
    controller = hinf_controller(_spec(), from_transfer_function(*plant), H)
    (pole, moved), = controller.synthesis.shifts
    assert pole == 0 and moved == pytest.approx(-1e-3)
    gamma, k = _mixsyn([1.0], np.polymul([1.0, 1e-3], [1.0, 1.0]))
    assert controller.synthesis.gamma == pytest.approx(gamma, rel=1e-6)
    # To 5e-3: this optimal K is ill-conditioned in the plant's coefficients (scaling
    # den by 1 + 1e-15 moves mixsyn's own K by 3e-4 at low frequency).
    omega = np.geomspace(1e-3, 0.9 * math.pi / H, 200)
    reference = control.sample_system(k, H, "tustin")(np.exp(1j * omega * H))
    np.testing.assert_allclose(_law_response(controller, omega), reference, rtol=5e-3)
    assert np.max(np.abs(_sampled_closed_loop_poles(k, *plant, H))) < 1.0
    assert "moved 0.001 rad/s to -0.001" in controller.record()["notes"][0]


def test_no_finite_gamma_is_a_synthesis_error():
    """W1 alone on a strictly proper plant: D12 = 0, SB10AD has no solution."""
    with pytest.raises(HinfSynthesisError, match="found no stabilising controller"):
        hinf_controller(_spec({"W1": WEIGHTS["W1"]}), from_transfer_function(*MSD), H)


def test_missing_slycot_is_said(monkeypatch):
    def missing(*args):
        raise control.ControlSlycot("can't find slycot subroutine sb10ad")

    monkeypatch.setattr(control, "mixsyn", missing)
    with pytest.raises(HinfSynthesisError, match="needs slycot"):
        hinf_controller(_spec(), from_transfer_function(*MSD), H)


_CLI_EXPERIMENT = """
version: 1
name: hinf-cli
plant: {kind: transfer_function, num: [1], den: [1, 0.5, 2]}
controller:
  kind: hinf
  weights:
    W1: {num: [0.5, 3.0], den: [1.0, 0.003]}
  sample_time: 0.001
reference: [{kind: step, amplitude: 1.0, at: 0.0}]
simulation: {duration: 1.0, dt: 0.001}
checks: [{metric: closed_loop_stable}]
"""


def test_cli_synthesis_failure_exits_3(tmp_path):
    path = tmp_path / "exp.yaml"
    path.write_text(textwrap.dedent(_CLI_EXPERIMENT), encoding="utf-8")
    result = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 3
    assert "found no stabilising controller" in result.stderr
    assert "Traceback" not in result.stderr


def test_cli_improper_weight_exits_2(tmp_path):
    path = tmp_path / "exp.yaml"
    text = textwrap.dedent(_CLI_EXPERIMENT).replace("den: [1.0, 0.003]", "den: [0.003]")
    path.write_text(text, encoding="utf-8")
    result = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "controller.weights.W1" in result.stderr and "proper weight" in result.stderr
