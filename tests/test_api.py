"""The notebook API: ctrlrun.load and ctrlrun.run."""

import math
import re

import pytest

import ctrlrun

# The seed's P study is one sweep file; "sweep=null" loads its nominal experiment (Kp = 1).
P_SWEEP = "experiments/p_first_order_sweep.yaml"
NOMINAL = "sweep=null"


def test_api_load_run_and_write_report(tmp_path):
    result = ctrlrun.run(ctrlrun.load(P_SWEEP, [NOMINAL]))
    # Closed form of the sampled loop (h = 0.01 s, Kp = 1, ZOH plant 1/(s+1)):
    # y[k+1] = p y[k] + (1 - e^{-h}) with p = 2 e^{-h} - 1, so y = 0.5 (1 - p^k) and the
    # 10-90 % rise takes ln(9) h / (-ln p) (continuous loop: ln(9)/2, 0.4 % longer).
    h = 0.01
    pole = 2 * math.exp(-h) - 1
    assert result.metrics["rise_time"] == pytest.approx(math.log(9) * h / -math.log(pole),
                                                        rel=1e-3)
    assert result.timeseries["y"][-1] == pytest.approx(0.5, abs=1e-6)
    assert result.passed
    report = result.write_report(tmp_path / "out")
    assert report == tmp_path / "out" / "report.md"
    assert report.is_file()


def test_api_overrides_apply_before_validation():
    experiment = ctrlrun.load(P_SWEEP, [NOMINAL, "controller.kp=3"])
    assert experiment.controller.kp == 3.0


def test_api_infinite_phase_margin_is_inf_in_metrics_json(tmp_path):
    # Reference: closed form. L = 0.5/(s + 1) (and its ZOH sample) has |L| <= 0.5 < 1 at
    # every frequency: no gain crossover, so the phase and delay margins are infinite
    # (math.inf; DESIGN.md: JSON "inf", ∞ in the report) and the crossover undefined (null).
    import json

    result = ctrlrun.run(ctrlrun.load(P_SWEEP, [NOMINAL, "controller.kp=0.5"]))
    assert result.metrics["phase_margin_deg"] == math.inf
    assert result.metrics["gain_crossover_rad_s"] is None
    result.write_report(tmp_path / "out")
    document = json.loads((tmp_path / "out" / "metrics.json").read_text(encoding="utf-8"))
    assert document["metrics"]["phase_margin_deg"] == "inf"
    assert document["metrics"]["delay_margin_s"] == "inf"
    assert document["metrics"]["gain_crossover_rad_s"] is None
    report = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert "| `phase_margin_deg` | ∞ |" in report


def test_api_model_copy_variant_is_derived_with_its_own_hash():
    # Reference: a variant built in Python is not the file: its source says "derived" and
    # its hash is that of its own content, i.e. of the same experiment loaded from text.
    base = ctrlrun.load(P_SWEEP, [NOMINAL])
    controller = base.controller.model_copy(update={"kp": 2.0})
    variant = base.model_copy(update={"controller": controller})
    base_result, variant_result = ctrlrun.run(base), ctrlrun.run(variant)
    assert base_result.source == P_SWEEP
    assert variant_result.source == f"<derived from {P_SWEEP}>"
    assert variant_result.experiment_sha256 != base_result.experiment_sha256
    reloaded = ctrlrun.load(P_SWEEP, [NOMINAL, "controller.kp=2"])
    assert variant_result.experiment_sha256 == ctrlrun.run(reloaded).experiment_sha256


def test_api_unstable_sampled_loop_below_divergence_limit_gets_null_metrics():
    # Reference: closed form of the sampled loop (ISSUE 7 §1's example): 1/(s+1), kp = 10,
    # h = 0.5 has the closed-loop pole z = e^(−h) − 10(1 − e^(−h)) = −3.33, |z| > 1, so y
    # reaches about 1.5e5 in 5 s without hitting the 1e9 divergence limit. No rise time
    # or peak is reported: null with a note.
    text = """\
version: 1
name: unstable-bounded
plant: {kind: transfer_function, num: [1], den: [1, 1]}
controller: {kind: pid, kp: 10, sample_time: 0.5}
simulation: {duration: 5.0, dt: 0.05}
"""
    from ctrlrun.spec import loads

    result = ctrlrun.run(loads(text))
    assert not result.analysis["closed_loop"]["stable"]
    pole = math.exp(-0.5) - 10 * (1 - math.exp(-0.5))
    assert result.analysis["closed_loop"]["spectral_radius"] == pytest.approx(abs(pole), rel=1e-9)
    for name in ("rise_time", "settling_time", "overshoot_percent", "peak", "peak_time",
                 "steady_state_value", "steady_state_error"):
        assert result.metrics[name] is None, name
    assert any("closed loop is unstable" in note for note in result.notes)


MIMO_PLANT = {"kind": "state_space", "A": [[-1.0, 0.0], [0.0, -2.0]],
              "B": [[1.0, 0.0], [0.0, 1.0]], "C": [[1.0, 0.0], [0.0, 1.0]]}


def _mimo(checks):
    from tests.conftest import make_experiment

    return make_experiment(
        plant=MIMO_PLANT, controller={"kind": "open_loop"},
        reference=[{"kind": "step", "amplitude": 1.0, "channel": 1},
                   {"kind": "step", "amplitude": 2.0, "channel": 2}],
        simulation={"duration": 12.0, "dt": 0.001}, checks=checks)


def test_api_mimo_metrics_are_per_channel_and_checkable():
    # Reference: closed form of the decoupled plant dx_k/dt = −a_k x_k + u_k (a = 1, 2):
    # y_k = (A_k/a_k)(1 − e^(−a_k t)), so the 10–90 % rise time is ln 9 / a_k and the final
    # values 1 and 1; u_k = r_k gives max |u| = 1, 2 and ∫u² dt = 12, 48 over 12 s.
    result = ctrlrun.run(_mimo([{"metric": "y2.rise_time", "max": 1.2},
                                {"metric": "u2.max_abs_control", "min": 1.9}]))
    metrics = result.metrics
    assert metrics["y1.rise_time"] == pytest.approx(math.log(9), rel=1e-3)
    assert metrics["y2.rise_time"] == pytest.approx(math.log(9) / 2, rel=1e-3)
    assert metrics["y2.steady_state_value"] == pytest.approx(1.0, abs=1e-5)
    assert metrics["u1.max_abs_control"] == pytest.approx(1.0)
    assert metrics["u2.control_energy"] == pytest.approx(48.0, rel=1e-3)
    assert "rise_time" not in metrics  # no unnamed channel
    assert [check.passed for check in result.checks] == [True, True]


def test_api_mimo_report_names_the_channel_of_each_metric(tmp_path):
    report = ctrlrun.run(_mimo([])).write_report(tmp_path / "out").read_text(encoding="utf-8")
    assert "| `y2.rise_time` | 1.099 s | output y2: time from 10 % to 90 % of the step" in report
    assert "| `u1.max_abs_control` | 1 | input u1: largest \\|u\\| over the run |" in report


@pytest.mark.parametrize(("metric", "message"), [
    ("rise_time", "expected a per-output name (y1.rise_time … y2.rise_time), got 'rise_time'"),
    ("y3.rise_time", "expected a channel from 1 to 2 (y1 … y2), got 'y3.rise_time'"),
])
def test_api_mimo_check_names_a_channel_that_exists(metric, message):
    from ctrlrun.errors import SpecError

    with pytest.raises((SpecError, ValueError), match=re.escape(message)):
        _mimo([{"metric": metric, "max": 1.0}])


def test_api_siso_check_refuses_a_channel_name():
    from tests.conftest import make_experiment

    with pytest.raises(ValueError, match=re.escape(
            "expected rise_time (the plant has one output), got 'y1.rise_time'")):
        make_experiment(plant={"kind": "transfer_function", "num": [1], "den": [1, 1]},
                        controller={"kind": "open_loop"},
                        checks=[{"metric": "y1.rise_time", "max": 1.0}])
