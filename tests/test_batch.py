"""`ctrlrun batch`: the index rows, statuses, exit code, workers, resume and path expansion.

References: the closed-form steady state of P control on 1/(s + 1) (kp/(1 + kp)), and
`ctrlrun run` of the same file (a batch row must hold exactly its metrics.json).
"""

import json
import os
import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ctrlrun.cli import app

runner = CliRunner()

# P control (kp = 2) of 1/(s + 1): closed-loop pole at -3, so 5 s is 15 time constants.
PASSING = textwrap.dedent("""\
    version: 1
    name: passing
    plant: {kind: transfer_function, num: [1], den: [1, 1]}
    controller: {kind: pid, kp: 2, sample_time: 0.01}
    simulation: {duration: 5.0, dt: 0.01}
    report: {figures: []}
    checks:
      - {metric: closed_loop_stable}
    """)
FAILING = (PASSING.replace("name: passing", "name: failing")
           + "  - {metric: rise_time, max: 0.001}\n")
INVALID = PASSING.replace("name: passing", "name: invalid").replace("kp: 2", "kp: two")
# An unstable plant under too small a gain: the run diverges (exit 3).
DIVERGING = (PASSING.replace("name: passing", "name: diverging").replace("den: [1, 1]",
             "den: [1, -1]").replace("kp: 2", "kp: 0.5").replace("duration: 5.0",
                                                                  "duration: 100.0"))


def _folder(tmp_path: Path) -> Path:
    folder = tmp_path / "exps"
    folder.mkdir()
    for name, text in (("a_passing", PASSING), ("b_failing", FAILING), ("c_invalid", INVALID),
                       ("d_diverging", DIVERGING)):
        (folder / f"{name}.yaml").write_text(text, encoding="utf-8")
    return folder


def _batch(*args: str) -> tuple[int, str]:
    """``ctrlrun batch ARGS --quiet``, serial unless ARGS say otherwise (a pool's cold
    start, its imports, costs more than a few quick experiments)."""
    serial = [] if {"--workers", "--dask", "--dask-local"} & set(args) else ["--workers", "1"]
    result = runner.invoke(app, ["batch", *args, "--quiet", *serial])
    return result.exit_code, result.stderr


def _index(out: Path) -> list[dict]:
    return json.loads((out / "index.json").read_text(encoding="utf-8"))["experiments"]


def test_batch_folder_rows_statuses_and_exit_code(tmp_path):
    folder, out = _folder(tmp_path), tmp_path / "out"
    code, stderr = _batch(str(folder), "--out", str(out))
    # Invalid (2) beats run failed (3), which beats a failed check (1).
    assert code == 2
    rows = _index(out)
    assert [set(row) for row in rows] == [{"file", "name", "status", "exit_code", "metrics",
                                           "checks", "report"}] * 4
    assert [(row["name"], row["status"], row["exit_code"]) for row in rows] == [
        ("passing", "passed", 0), ("failing", "failed check", 1), (None, "invalid", 2),
        ("diverging", "run failed", 3)]
    assert [row["file"] for row in rows] == [str(folder / f) for f in (
        "a_passing.yaml", "b_failing.yaml", "c_invalid.yaml", "d_diverging.yaml")]
    passing, failing, invalid, diverging = rows
    # Closed form: P control kp = 2 of 1/(s + 1) settles at kp / (1 + kp) = 2/3.
    assert passing["metrics"]["steady_state_value"] == pytest.approx(2 / 3, abs=1e-3)
    assert passing["checks"] == [{"metric": "closed_loop_stable", "passed": True, "value": True,
                                  "min": None, "max": None, "note": ""}]
    assert passing["report"] == "passing/report.md"
    assert (out / "passing" / ".ctrlrun-manifest.json").is_file()
    assert [c["passed"] for c in failing["checks"]] == [True, False]
    assert invalid["report"] is None and invalid["metrics"] == {} and invalid["checks"] == []
    assert diverging["report"] is None and not (out / "diverging").exists()
    # The invalid file is located (file:line:col) on stderr and in index.md.
    where = f"{folder / 'c_invalid.yaml'}:4:25: controller.kp: expected a valid number"
    assert where in stderr
    index_md = (out / "index.md").read_text(encoding="utf-8")
    assert where in index_md
    assert "simulation diverged at t = " in index_md
    assert "| passing | ✅ passed |" in index_md
    assert "❌ rise_time" in index_md and "[passing/report.md](passing/report.md)" in index_md


def test_batch_row_holds_the_metrics_of_ctrlrun_run(tmp_path):
    folder, out = _folder(tmp_path), tmp_path / "out"
    _batch(str(folder / "a_passing.yaml"), "--out", str(out))
    single = tmp_path / "single"
    result = runner.invoke(app, ["run", str(folder / "a_passing.yaml"), "--out", str(single),
                                 "-q"])
    assert result.exit_code == 0, result.stderr
    recorded = json.loads((single / "metrics.json").read_text(encoding="utf-8"))
    assert _index(out)[0]["metrics"] == recorded["metrics"]


def test_batch_two_workers_give_the_serial_index(tmp_path):
    folder = _folder(tmp_path)
    _batch(str(folder), "--out", str(tmp_path / "serial"))
    code, _ = _batch(str(folder), "--out", str(tmp_path / "pool"), "--workers", "2")
    assert code == 2
    serial = (tmp_path / "serial" / "index.json").read_bytes()
    assert (tmp_path / "pool" / "index.json").read_bytes() == serial


def test_batch_resume_reruns_only_the_edited_file(tmp_path):
    folder, out = _folder(tmp_path), tmp_path / "out"
    _batch(str(folder), "--out", str(out))
    old = 1_000_000_000
    for name in ("passing", "failing"):
        os.utime(out / name / "metrics.json", (old, old))
    edited = folder / "b_failing.yaml"
    edited.write_text(FAILING.replace("kp: 2", "kp: 3"), encoding="utf-8")
    code, _ = _batch(str(folder), "--out", str(out), "--resume")
    assert code == 2
    assert (out / "passing" / "metrics.json").stat().st_mtime == old
    assert (out / "failing" / "metrics.json").stat().st_mtime != old
    # Closed form: kp = 3 settles at 3/4; the resumed row is read back unchanged.
    rows = _index(out)
    assert rows[1]["metrics"]["steady_state_value"] == pytest.approx(3 / 4, abs=1e-3)
    assert rows[0]["metrics"]["steady_state_value"] == pytest.approx(2 / 3, abs=1e-3)


def test_batch_folders_and_globs_expand_sorted_files_in_input_order(tmp_path):
    folder = tmp_path / "exps"
    folder.mkdir()
    for stem in ("z", "a", "m"):
        (folder / f"{stem}.yaml").write_text(PASSING.replace("name: passing", f"name: {stem}"),
                                             encoding="utf-8")
    (folder / "notes.txt").write_text("not an experiment", encoding="utf-8")
    _batch(str(folder), "--out", str(tmp_path / "folder"))
    assert [row["name"] for row in _index(tmp_path / "folder")] == ["a", "m", "z"]
    # A glob is sorted; a file given again is run once, where it first appears.
    _batch(str(folder / "z.yaml"), str(folder / "*.yaml"), "--out", str(tmp_path / "glob"))
    assert [row["name"] for row in _index(tmp_path / "glob")] == ["z", "a", "m"]


def test_batch_missing_path_is_an_invalid_row(tmp_path):
    code, stderr = _batch(str(tmp_path / "nothing*.yaml"), "--out", str(tmp_path / "out"))
    assert code == 2
    assert _index(tmp_path / "out")[0]["status"] == "invalid"
    assert "nothing*.yaml:1:1: (file): no experiment file matches" in stderr


def test_batch_same_name_twice_exits_2_before_running(tmp_path):
    folder = tmp_path / "exps"
    folder.mkdir()
    for stem in ("one", "two"):
        (folder / f"{stem}.yaml").write_text(PASSING, encoding="utf-8")
    code, stderr = _batch(str(folder), "--out", str(tmp_path / "out"))
    assert code == 2
    assert "both have name 'passing'" in stderr
    assert not (tmp_path / "out").exists()


def test_batch_never_replaces_an_index_it_did_not_write(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "index.md").write_text("my notes\n", encoding="utf-8")
    code, stderr = _batch(str(_folder(tmp_path) / "a_passing.yaml"), "--out", str(out))
    assert code == 2
    assert "index.md: the file exists and was not written by ctrlrun" in stderr
    assert (out / "index.md").read_text(encoding="utf-8") == "my notes\n"
    assert not (out / "passing").exists()


def test_batch_is_in_the_readme_command_table():
    readme = (Path(__file__).parent.parent / "README.md").read_text(encoding="utf-8")
    assert ("| `ctrlrun batch PATHS... [--out DIR] [--workers N \\| --dask ADDRESS \\| "
            "--dask-local N] [--resume] [--quiet]` |") in readme


def test_batch_exit_code_run_failed_beats_failed_check_beats_passed(tmp_path):
    folder = _folder(tmp_path)
    files = [str(folder / f"{stem}.yaml") for stem in ("a_passing", "b_failing", "d_diverging")]
    assert _batch(*files, "--out", str(tmp_path / "three"))[0] == 3
    assert _batch(*files[:2], "--out", str(tmp_path / "one"))[0] == 1
    assert _batch(files[0], "--out", str(tmp_path / "zero"))[0] == 0


def test_batch_off_a_terminal_prints_plain_progress_lines(tmp_path):
    # CliRunner's stderr is not a terminal: no rich bar, a plain line per tenth of the
    # work with the elapsed time (and the ETA before the end); --quiet prints none.
    folder = _folder(tmp_path)
    files = [str(folder / f"{stem}.yaml") for stem in ("a_passing", "b_failing")]
    result = runner.invoke(app, ["batch", *files, "--out", str(tmp_path / "out"),
                                 "--workers", "1"])
    lines = [line for line in result.stderr.splitlines() if line.startswith("batch: ")]
    assert len(lines) == 2
    assert lines[0].startswith("batch: 1/2 experiments (passing: passed), ")
    assert lines[1].startswith("batch: 2/2 experiments (failing: failed check), ")
    assert "ETA" in lines[0] and "ETA" not in lines[1]
    quiet = runner.invoke(app, ["batch", *files, "--out", str(tmp_path / "quiet"),
                                "--workers", "1", "--quiet"])
    assert "batch: " not in quiet.stderr
