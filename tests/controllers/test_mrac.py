"""MRAC (``kind: mrac``) on the seed's case, against an independent SciPy solve_ivp of the
continuous adaptive loop, the Lyapunov identity V(T) − V(0) = a_m·∫e² dt, and the MIT
rule's known failure at a large γ·r²."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ctrlrun.errors import SpecError
from ctrlrun.pipeline import run
from ctrlrun.spec import load, loads

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"
A, B, A_M, B_M, GAMMA = -2.0, 3.0, -5.0, 5.0, 10.0   # the seed's numbers
THETA_STAR, K_STAR = B_M / B, (A_M - A) / B
HALF_PERIOD = 2 * math.pi                          # r = sign(sin(0.5·t))


def continuous_loop(rule: str, t: np.ndarray, amplitude: float = 1.0) -> np.ndarray:
    """[y, y_m, θ̂, k̂] of the continuous loop at ``t``: ẏ = a·y + b·(θ̂·r + k̂·y), the
    reference model, the rule's gain ODEs (MIT: with φ' = a_m·(φ − r), a_m·(φ − y)).
    Integrated by SciPy's DOP853 at tight tolerance, one segment per constant r (the
    reference is discontinuous at its switches)."""
    def rhs(_, z, r):
        y, y_m, theta, k, phi_r, phi_y = z
        e = y - y_m
        drive_r, drive_y = (r, y) if rule == "lyapunov" else (phi_r, phi_y)
        return [A * y + B * (theta * r + k * y), A_M * y_m + B_M * r, -GAMMA * e * drive_r,
                -GAMMA * e * drive_y, A_M * (phi_r - r), A_M * (phi_y - y)]

    out = np.empty((4, t.size))
    z = np.zeros(6)
    start = 0.0
    while start < t[-1]:
        end = min(start + HALF_PERIOD, t[-1])
        r = amplitude if round(start / HALF_PERIOD) % 2 == 0 else -amplitude
        inside = (t >= start) & (t <= end)
        sol = solve_ivp(rhs, (start, end), z, args=(r,), method="DOP853", rtol=1e-11,
                        atol=1e-12, t_eval=t[inside], dense_output=False)
        out[:, inside] = sol.y[:4]
        z = solve_ivp(rhs, (start, end), z, args=(r,), method="DOP853", rtol=1e-11,
                      atol=1e-12).y[:, -1]
        start = end
    return out


def _run(name: str, *overrides: str):
    result = run(load(EXPERIMENTS / name, overrides=overrides))
    return result, result.timeseries


@pytest.mark.parametrize("rule", ["lyapunov", "mit"])
def test_mrac_seed_case_follows_the_model_and_its_gains_reach_the_matching_values(rule):
    # Reference: θ* = b_m/b = 5/3 and k* = (a_m − a)/b = −1 (model matching, closed form).
    _result, ts = _run(f"mrac_seed_{rule}.yaml")
    e = np.abs(ts["e"])
    assert e[ts.t > 30].max() < 0.05
    assert ts["theta_hat"][-1] == pytest.approx(THETA_STAR, abs=0.05)
    assert ts["k_hat"][-1] == pytest.approx(K_STAR, abs=0.05)
    np.testing.assert_allclose(ts["e"], ts["y"] - ts["y_m"], atol=1e-12)


@pytest.mark.parametrize("rule", ["lyapunov", "mit"])
def test_mrac_sampled_loop_is_the_continuous_loop_to_first_order_in_h(rule):
    # Reference: SciPy solve_ivp of the continuous adaptive loop. The sampled loop holds
    # u over h and adapts by forward Euler: its error is O(h), so it halves with h.
    errors = []
    for h in (0.002, 0.001):
        _, ts = _run(f"mrac_seed_{rule}.yaml", "simulation.duration=10",
                     f"simulation.dt={h}", f"controller.sample_time={h}")
        exact = continuous_loop(rule, ts.t)
        errors.append(max(np.max(np.abs(ts[name] - exact[row]))
                          for row, name in ((0, "y"), (2, "theta_hat"), (3, "k_hat"))))
    assert errors[1] < 20 * 0.001
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.15), errors


def test_mrac_lyapunov_function_falls_as_a_m_times_the_integral_of_e_squared():
    # Reference: V̇ = a_m·e² along the continuous loop (the rule's derivation), so
    # V(T) − V(0) = a_m·∫e² dt; the sampled loop keeps it to O(h).
    result, ts = _run("mrac_seed_lyapunov.yaml", "simulation.duration=10")
    V = ts["V"]
    assert V[0] == pytest.approx(0.5 * B * (THETA_STAR**2 + K_STAR**2) / GAMMA, rel=1e-12)
    dt = ts.t[1] - ts.t[0]
    assert V[-1] - V[0] == pytest.approx(A_M * np.sum(ts["e"][:-1] ** 2) * dt, rel=0.02)
    assert np.max(np.diff(V)) < 1e-4 * V[0]
    argument = result.analysis["stability_argument"]
    assert argument["theta_star"] == pytest.approx(THETA_STAR)
    assert "V̇ = a_m·e² ≤ 0" in argument["argument"]


def test_mrac_mit_rule_drifts_where_the_lyapunov_rule_converges():
    # Same γ = 10, r = ±5 (γ·r² = 250): the MIT rule's gains drift away from θ*, k* (the
    # continuous loop drifts too: solve_ivp), the Lyapunov rule's reach them.
    mit, _ = _run("mrac_mit_large_reference.yaml", "simulation.duration=20")
    lyapunov, _ = _run("mrac_lyapunov_large_reference.yaml", "simulation.duration=20")
    assert lyapunov.metrics["parameter_error_final"] < 0.01
    assert mit.metrics["parameter_error_final"] > 30
    assert mit.metrics["model_error_max"] > 40 * lyapunov.metrics["model_error_max"]
    exact = continuous_loop("mit", np.array([0.0, 20.0]), amplitude=5.0)
    assert exact[2, -1] - THETA_STAR > 30


def test_mrac_run_report_gives_the_argument_and_no_margins():
    result, _ts = _run("mrac_seed_mit.yaml", "simulation.duration=2")
    assert "closed_loop" not in result.analysis and "loop" not in result.analysis
    assert "no stability guarantee" in result.analysis["stability_argument"]["argument"]
    assert result.metrics.get("phase_margin_deg") is None
    assert any("mrac law is not linear" in note for note in result.notes)


_MRAC = ("version: 1\nname: m\nplant: {kind: transfer_function, num: [3], den: [1, 2]}\n"
         "controller: {kind: mrac, reference_model: {a_m: %s, b_m: 5}, gamma: {theta: 1, k: 1}}\n"
         "simulation: {duration: 1}\n%s")


def test_mrac_spec_refuses_an_unstable_model_and_margin_metrics_of_other_kinds():
    with pytest.raises(SpecError) as error:
        loads(_MRAC % ("0.5", ""))
    assert error.value.first.field == "controller.reference_model.a_m"
    with pytest.raises(SpecError) as error:
        loads(_MRAC % ("-5", "checks: [{metric: reaching_time, max: 1}]\n"))
    assert "expected controller kind sliding_mode for reaching_time" in str(error.value)


def test_mrac_without_a_first_order_plant_has_no_lyapunov_function():
    text = (_MRAC % ("-5", "")).replace("den: [1, 2]", "den: [1, 3, 2]")
    result = run(loads(text))
    assert "V" not in result.timeseries.signals
    assert result.metrics["parameter_error_final"] is None
    assert "no matching gains" in result.analysis["stability_argument"]["note"]
