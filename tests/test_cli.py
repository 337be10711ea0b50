"""The command line as a user drives it: exit codes, first stderr lines, outputs."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ctrlrun.cli import app

runner = CliRunner()

VALID = textwrap.dedent("""\
    version: 1
    name: cli-case
    plant: {kind: transfer_function, num: [1], den: [1, 1]}
    controller:
      kind: pid
      kp: 2
      ki: 1
      sample_time: 0.01
    simulation: {duration: 20.0, dt: 0.01}
    checks:
      - {metric: closed_loop_stable}
    """)


def _write(tmp_path: Path, text: str, name: str = "exp.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_cli_run_writes_the_contract_outputs(tmp_path):
    exp = _write(tmp_path, VALID)
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(exp), "--out", str(out), "--formats", "png,svg"])
    assert result.exit_code == 0, result.stderr
    for name in ("report.md", "metrics.json", "timeseries.csv", "experiment.resolved.yaml",
                 "figures/response.png", "figures/response.svg", "figures/control.png"):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"experiment", "overrides", "metrics", "analysis", "checks",
                            "versions", "experiment_sha256"}
    # --formats is applied as an override of report.formats, and recorded as one.
    assert metrics["overrides"] == {"report.formats": ["png", "svg"]}
    # Closed form: PI on 1/(s+1) has zero steady-state error.
    assert metrics["metrics"]["steady_state_error"] == pytest.approx(0.0, abs=2e-3)
    assert (out / "timeseries.csv").read_text().splitlines()[0].startswith("t,r,y,u,x1")
    assert "report.md" in result.stdout


def test_cli_run_resolved_experiment_reproduces_the_run(tmp_path):
    # The resolved file must load and give the same metrics (every default filled in).
    out = tmp_path / "out"
    runner.invoke(app, ["run", str(_write(tmp_path, VALID)), "--out", str(out)])
    again = tmp_path / "again"
    result = runner.invoke(app, ["run", str(out / "experiment.resolved.yaml"), "--out", str(again)])
    assert result.exit_code == 0, result.stderr
    first = json.loads((out / "metrics.json").read_text())["metrics"]
    second = json.loads((again / "metrics.json").read_text())["metrics"]
    assert first == second


def test_cli_run_failed_check_exits_1(tmp_path):
    exp = _write(tmp_path, VALID + "  - {metric: rise_time, max: 0.01}\n")
    result = runner.invoke(app, ["run", str(exp), "--out", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 1
    assert result.stderr.splitlines()[0].startswith(f"{exp}: check failed: rise_time = ")
    assert (tmp_path / "out" / "report.md").is_file()


def test_cli_run_set_overrides_a_field(tmp_path):
    exp = _write(tmp_path, VALID)
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(exp), "--out", str(out), "--set", "controller.ki=0"])
    assert result.exit_code == 0, result.stderr
    # Closed form: P control (kp = 2) of 1/(s+1) settles at kp/(1 + kp) = 2/3.
    value = json.loads((out / "metrics.json").read_text())["metrics"]["steady_state_value"]
    assert value == pytest.approx(2 / 3, abs=1e-3)


def test_cli_run_divergence_exits_3_and_writes_nothing(tmp_path):
    exp = _write(tmp_path, VALID.replace("den: [1, 1]", "den: [1, -1]").replace("kp: 2", "kp: 0.5")
                 .replace("ki: 1", "ki: 0").replace("duration: 20.0", "duration: 100.0"))
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(exp), "--out", str(out), "--quiet"])
    assert result.exit_code == 3
    assert result.stderr.splitlines()[0].startswith("error: simulation diverged at t = ")
    assert not out.exists()


def test_cli_run_several_files_go_to_their_own_folders(tmp_path):
    one = _write(tmp_path, VALID, "one.yaml")
    two = _write(tmp_path, VALID.replace("cli-case", "cli-case-2"), "two.yaml")
    result = runner.invoke(app, ["run", str(one), str(two), "--out", str(tmp_path / "all"), "-q"])
    assert result.exit_code == 0, result.stderr
    assert (tmp_path / "all" / "cli-case" / "report.md").is_file()
    assert (tmp_path / "all" / "cli-case-2" / "report.md").is_file()


def test_cli_validate_accepts_every_example():
    files = sorted(str(p) for p in Path("experiments").glob("*.yaml"))
    result = runner.invoke(app, ["validate", *files])
    assert result.exit_code == 0, result.stderr
    assert result.stdout.count(": valid") == len(files)


def test_cli_schema_matches_the_committed_file(tmp_path):
    # schemas/experiment.schema.json must be regenerated whenever the models change.
    out = tmp_path / "schema.json"
    result = runner.invoke(app, ["schema", "--out", str(out)])
    assert result.exit_code == 0, result.stderr
    committed = Path("schemas/experiment.schema.json").read_text(encoding="utf-8")
    assert out.read_text(encoding="utf-8") == committed, "run: ctrlrun schema --out " \
        "schemas/experiment.schema.json"


@pytest.mark.parametrize("template", ["pid", "open_loop", "lqr"])
def test_cli_new_scaffolds_a_valid_experiment(tmp_path, template):
    target = tmp_path / "mine.yaml"
    result = runner.invoke(app, ["new", "mine", "--template", template, "--out", str(target)])
    assert result.exit_code == 0, result.stderr
    assert runner.invoke(app, ["validate", str(target)]).exit_code == 0
    assert runner.invoke(app, ["new", "mine", "--out", str(target)]).exit_code == 2


@pytest.mark.parametrize("template", ["pid", "open_loop", "lqr"])
def test_cli_new_then_run_passes_its_own_checks(tmp_path, template):
    # Reference: the template's declared checks (ISSUE 7 §6: `ctrlrun new NAME && ctrlrun
    # run NAME.yaml` must pass them): exit 0, every check in metrics.json passed.
    target = tmp_path / "mine.yaml"
    assert runner.invoke(app, ["new", "mine", "--template", template, "--out",
                               str(target)]).exit_code == 0
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(target), "--out", str(out)])
    assert result.exit_code == 0, result.stdout + result.stderr
    checks = json.loads((out / "metrics.json").read_text())["checks"]
    assert checks and all(check["passed"] for check in checks)


def test_cli_help_lists_the_commands():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for command in ("run", "validate", "schema", "new"):
        assert command in result.stdout


def test_cli_run_records_set_overrides_and_hashes_the_resolved_experiment(tmp_path):
    # Reference: the same experiment written out by hand (kp: 20, ki: 3 in the file) must
    # give the same experiment_sha256 as the base file with --set; other values another.
    exp = _write(tmp_path, VALID)
    by_hand = _write(tmp_path, VALID.replace("kp: 2", "kp: 20").replace("ki: 1", "ki: 3"),
                     "by_hand.yaml")

    def run(path: Path, out: str, *sets: str) -> dict:
        args = ["run", str(path), "--out", str(tmp_path / out)]
        for item in sets:
            args += ["--set", item]
        result = runner.invoke(app, args)
        assert result.exit_code == 0, result.stderr
        return json.loads((tmp_path / out / "metrics.json").read_text())

    first = run(exp, "a", "controller.kp=20", "controller.ki=3")
    assert list(first["overrides"].items()) == [("controller.kp", 20), ("controller.ki", 3)]
    assert run(exp, "b", "controller.kp=20", "controller.ki=3")["experiment_sha256"] == \
        first["experiment_sha256"]
    assert run(by_hand, "c")["experiment_sha256"] == first["experiment_sha256"]
    assert run(exp, "d", "controller.kp=21", "controller.ki=3")["experiment_sha256"] != \
        first["experiment_sha256"]
    assert run(exp, "e")["experiment_sha256"] != first["experiment_sha256"]
    header = (tmp_path / "a" / "report.md").read_text(encoding="utf-8").splitlines()[4]
    assert header == "Overrides (`--set`): `controller.kp=20`, `controller.ki=3`."


def test_cli_python_dash_m_ctrlrun_is_the_command():
    # `python -m ctrlrun` runs the same entry point as the console script.
    out = subprocess.run([sys.executable, "-m", "ctrlrun", "validate",
                          "experiments/oven_pid.yaml"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "experiments/oven_pid.yaml: valid"
