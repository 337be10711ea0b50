"""Malformed experiments: exit 2, `file:line:col: field: message`, nothing written."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from ctrlrun.cli import app
from ctrlrun.errors import SpecError
from ctrlrun.spec import loads

BASE = """\
version: 1
name: bad-case
plant:
  kind: transfer_function
  num: [1]
  den: [1, 1]
controller:
  kind: pid
  kp: 2
  ki: 1
  sample_time: 0.01
simulation: {duration: 5.0, dt: 0.01}
checks:
  - {metric: closed_loop_stable}
"""


def _edit(edits: dict[int, str | None]) -> str:
    """BASE with 1-based lines replaced (None deletes the line)."""
    lines = BASE.splitlines()
    for number, text in sorted(edits.items(), reverse=True):
        if text is None:
            del lines[number - 1]
        else:
            lines[number - 1] = text
    return "\n".join(lines) + "\n"


# (case, edits to BASE, expected first stderr line after "bad.yaml:").
# Line numbers are read off the edited text by hand: they are the reference.
CASES = [
    ("yaml_syntax", {6: "  den: [1, 1"},
     "6:8: (document): invalid YAML: expected ',' or ']', but got ':' at line 7 "
     "(while parsing a flow sequence that starts here)"),
    ("duplicate_key", {10: "  ki: 1\n  kp: 3"},
     "11:3: controller.kp: duplicate key 'kp'"),
    ("unknown_key", {9: "  kpp: 2"},
     "9:3: controller.kpp: unknown field 'kpp' (did you mean 'kp'?); expected one of: "
     "anti_windup, derivative, form, kd, ki, kind, kp, output_limits, sample_time, "
     "setpoint_weight, td, ti, tracking_time_constant, tuning"),
    ("wrong_type", {9: "  kp: abc"},
     "9:3: controller.kp: expected a valid number, got string 'abc'"),
    ("negative_duration", {12: "simulation: {duration: -1, dt: 0.01}"},
     "12:14: simulation.duration: expected a value greater than 0, got -1"),
    ("zero_duration", {12: "simulation: {duration: 0, dt: 0.01}"},
     "12:14: simulation.duration: expected a value greater than 0, got 0"),
    ("improper_tf", {5: "  num: [1, 2, 3]"},
     "5:3: plant.num: expected a proper transfer function (numerator degree <= 1), "
     "got degree 2"),
    ("sample_time_not_multiple", {11: "  sample_time: 0.015"},
     "11:3: controller.sample_time: expected a whole multiple of simulation.dt (0.01), "
     "got 0.015"),
    ("list_for_mapping", {3: "plant: [1, 2]", 4: None, 5: None, 6: None},
     "3:1: plant: expected a mapping, got a list of 2"),
    ("unknown_plant_kind", {4: "  kind: transfer_fn"},
     "4:3: plant.kind: expected one of transfer_function, state_space, zpk, nonlinear, "
     "library, got 'transfer_fn' (did you mean 'transfer_function'?)"),
    ("unknown_metric", {14: "  - {metric: overshoot}"},
     "14:6: checks[0].metric: expected one of rise_time, settling_time, overshoot_percent, "
     "undershoot_percent, peak, peak_time, steady_state_value, steady_state_error, iae, ise, "
     "itae, max_abs_control, control_energy, gain_margin, gain_margin_db, phase_margin_deg, "
     "delay_margin_s, sensitivity_peak, disk_margin, disk_gain_margin_db, "
     "disk_phase_margin_deg, closed_loop_stable, routh_stable, controllable, "
     "observable, lyapunov_stable, solve_time_median_ms, solve_time_p95_ms, solve_time_max_ms, "
     "infeasible_steps, tracking_error_rms, tracking_error_max, model_error_max, "
     "model_error_final, parameter_error_final, reaching_time, control_total_variation, "
     "schedule_min_gain_margin_db, schedule_min_phase_margin_deg (per channel with several "
     "outputs or inputs: y<k>.<metric>, u<k>.<metric>), got string 'overshoot' "
     "(did you mean 'overshoot_percent'?)"),
    ("version", {1: "version: 2"}, "1:1: version: expected one of 1, got 2"),
    ("output_limits_order", {11: "  sample_time: 0.01\n  output_limits: [5, 1]"},
     "12:3: controller.output_limits: expected [min, max] with min < max, got [5.0, 1.0]"),
    ("bad_name", {2: "name: bad case"},
     "2:1: name: expected text matching ^[A-Za-z0-9][A-Za-z0-9_.-]*$, got string 'bad case'"),
    ("dt_above_duration", {12: "simulation: {duration: 0.5, dt: 1.0}"},
     "12:29: simulation.dt: expected dt <= duration (0.5), got 1.0"),
    ("check_without_limit", {14: "  - {metric: rise_time}"},
     "14:6: checks[0].metric: expected min and/or max for rise_time, got neither"),
    ("derivative_on", {11: "  sample_time: 0.01\n  derivative: {on: eror}"},
     "12:16: controller.derivative.on: expected one of error, measurement, got string 'eror' "
     "(did you mean 'error'?)"),
    ("infinite_gain", {9: "  kp: .inf"}, "9:3: controller.kp: expected a finite number, got inf"),
    ("missing_section", {12: None},
     "1:1: simulation: expected a value (required field), got nothing"),
    ("empty_list", {5: "  num: []"},
     "5:3: plant.num: expected at least 1 item, got a list of 0"),
    ("tab_indent", {9: "\tkp: 2"},
     "9:1: (document): invalid YAML: found character '\\t' that cannot start any token"),
]


@pytest.mark.parametrize(("case", "edits", "expected"), CASES, ids=[c[0] for c in CASES])
def test_loader_malformed_experiment_exits_2_with_location(tmp_path, case, edits, expected):
    source = tmp_path / "bad.yaml"
    source.write_text(_edit(edits), encoding="utf-8")
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["run", str(source), "--out", str(out)])
    assert result.exit_code == 2
    assert result.stderr.splitlines()[0] == f"{source}:{expected}"
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


def test_loader_empty_file_is_invalid(tmp_path):
    source = tmp_path / "empty.yaml"
    source.write_text("", encoding="utf-8")
    result = CliRunner().invoke(app, ["validate", str(source)])
    assert result.exit_code == 2
    assert result.stderr.splitlines()[0] == (
        f"{source}:1:1: (document): expected a mapping (version, name, plant, controller, "
        "simulation, ...), got an empty file")


def test_loader_reports_every_issue_sorted_by_line():
    text = _edit({4: "  kind: transfer_fn", 9: "  kp: abc", 12: "simulation: {duration: -1}"})
    with pytest.raises(SpecError) as info:
        loads(text, name="many.yaml")
    assert [(i.line, i.field) for i in info.value.issues] == [
        (4, "plant.kind"), (9, "controller.kp"), (12, "simulation.duration")]


def test_loader_yaml_12_scalars():
    # YAML 1.2: `on` is a plain key (YAML 1.1 would read True) and 1e-3 is a float.
    experiment = loads(_edit({11: "  sample_time: 1e-2\n  derivative: {on: error}"}))
    assert experiment.controller.derivative.on == "error"
    assert experiment.controller.sample_time == 0.01


def test_loader_override_error_names_the_override():
    with pytest.raises(SpecError) as info:
        loads(BASE, name="x.yaml", overrides=["controller.kp=abc"])
    assert str(info.value) == ("x.yaml:9:3: controller.kp: expected a valid number, got "
                               "string 'abc' (value from --set)")


def test_loader_never_runs_yaml_tags(tmp_path):
    # The safe loader refuses python/object tags instead of constructing them.
    text = BASE.replace("name: bad-case", "name: !!python/object/apply:os.system ['true']")
    with pytest.raises(SpecError, match=r":2:7: \(document\): invalid YAML value"):
        loads(text)
    assert Path(tmp_path).exists()


def test_loader_override_index_beyond_the_list_is_explained():
    with pytest.raises(SpecError) as info:
        loads(BASE, name="x.yaml", overrides=["checks[3].max=1"])
    assert str(info.value) == ("x.yaml:1:1: --set checks[3].max: expected an index below 1 "
                               "(checks has 1 item(s) in the file), got 3")


@pytest.mark.parametrize("value", ["1", "012", "-3", "+7", "1e-3", ".5", "1.", "+2.5E+3",
                                   "0x1f", ".inf", "inf", "1_000", "[1, 2]", "0.30000000000000004"])
def test_loader_override_value_reads_as_its_yaml(value):
    """An override's value (numbers read without composing YAML) equals what the loader's
    own YAML 1.2 composition of the same text gives — type and value."""
    from ctrlrun.spec.loader import parse_override
    from ctrlrun.spec.yaml_source import compose, construct

    _, got = parse_override(f"controller.kp={value}")
    expected = construct(compose(value))
    assert type(got) is type(expected) and got == expected


def test_loader_overridden_source_text_is_the_data_dumped_and_reloads_equal():
    """With overrides, the source's text (dumped on first use) loads back to the same
    experiment, hash included; without, it is the file's own text."""
    text = (Path(__file__).parents[2] / "experiments" / "pid_mass_spring_damper.yaml").read_text()
    plain = loads(text, name="pid_mass_spring_damper.yaml")
    assert plain._source.text == text
    varied = loads(text, name="pid_mass_spring_damper.yaml", overrides=["controller.kp=3.25"])
    again = loads(varied._source.text, name="again.yaml")
    assert again.model_dump() == varied.model_dump()
    assert again._source.sha256 == varied._source.sha256
    assert again.controller.kp == 3.25 and plain.controller.kp != 3.25
