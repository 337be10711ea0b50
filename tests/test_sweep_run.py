"""Running a sweep: variants.csv, failures recorded, executors, resume, `run` and `batch`.

References: the closed form Kp/(1 + Kp) of P control on 1/(s + 1); `ctrlrun run` of the
same variant written out as a file (its metrics.json); a serial run of the same sweep
(byte-identical variants.csv from a process pool and after an interrupted run).
"""

import csv
import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ctrlrun.cli import app
from ctrlrun.spec import load
from ctrlrun.sweep import plan_variants, run_chunk, work_folder

runner = CliRunner()

# P control of 1/(s + 1): settles at Kp/(1 + Kp); kp 1e200 is past the largest gain.
P_SWEEP = textwrap.dedent("""\
    version: 1
    name: p-sweep
    plant: {kind: transfer_function, num: [1], den: [1, 1]}
    controller: {kind: pid, kp: 1, sample_time: 0.01}
    simulation: {duration: 5.0, dt: 0.01}
    report: {figures: []}
    checks:
      - {metric: steady_state_value, min: 0.6}
    sweep:
      parameters:
        controller.kp: [1, 5, 1e200]
    """)
# The seed PID on a mass-spring-damper with a load step and measurement noise, m, b and k
# drawn ±20 % (a disturbance's model is made at run time: variants travel as their data).
MONTE_CARLO = textwrap.dedent("""\
    version: 1
    name: msd-mc
    plant: {kind: library, model: mass_spring_damper, params: {m: 1.0, b: 0.5, k: 2.0}}
    controller: {kind: pid, kp: 15, ki: 8, kd: 3, derivative: {filter_time_constant: 0.01},
                 sample_time: 0.01}
    disturbances:
      - {kind: step, amplitude: 1.0, at: 0.5, enters: input}
    noise:
      - {kind: gaussian, std: 0.001, seed: 3}
    simulation: {duration: 3.0, dt: 0.01}
    report: {figures: [], variants: none}
    checks:
      - {metric: closed_loop_stable}
      - {metric: phase_margin_deg, min: 45}
    sweep:
      samples: SAMPLES
      seed: 7
      parameters:
        plant.params.m: {relative: 0.2}
        plant.params.b: {relative: 0.2}
        plant.params.k: {relative: 0.2}
    """)


def _write(tmp_path: Path, text: str, name: str = "sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "variants.csv").open(encoding="utf-8", newline="") as stream:
        return list(csv.DictReader(stream))


def test_sweep_run_records_failed_check_and_invalid_variant_and_goes_on(tmp_path):
    file = _write(tmp_path, P_SWEEP)
    result = runner.invoke(app, ["run", str(file), "--out", str(tmp_path / "out"),
                                 "--workers", "1"])
    assert result.exit_code == 2, result.output  # invalid (2) beats a failed check (1)
    assert "3 variants: 1 passed, 1 failed a check, 1 invalid" in result.stdout
    assert f"{file}: variant 2 (controller.kp=1e+200): {file}:4:" in result.stderr
    rows = _rows(tmp_path / "out")
    assert [r["variant"] for r in rows] == ["0", "1", "2"]
    assert [r["status"] for r in rows] == ["failed check", "passed", "invalid"]
    assert [r["check.steady_state_value"] for r in rows] == ["fail", "pass", ""]
    for row, kp in zip(rows[:2], (1, 5), strict=True):
        assert float(row["steady_state_value"]) == pytest.approx(kp / (1 + kp), abs=1e-4)
    assert rows[2]["controller.kp"] == "1e+200"
    assert "controller.kp: expected a magnitude <= 1e+100" in rows[2]["error"]
    assert rows[2]["error"].endswith("(value from the sweep)")
    header = next(csv.reader((tmp_path / "out" / "variants.csv").open()))
    assert header[:3] == ["variant", "controller.kp", "rise_time"]
    assert header[-3:] == ["check.steady_state_value", "status", "error"]
    # report.variants defaults to failed: only the variant whose check failed has a folder.
    assert (tmp_path / "out" / "variants" / "0" / "report.md").is_file()
    assert not (tmp_path / "out" / "variants" / "1").exists()


def test_sweep_run_bad_path_is_exit_2_with_its_position(tmp_path):
    file = _write(tmp_path, P_SWEEP.replace("controller.kp: [", "controller.kq: ["))
    result = runner.invoke(app, ["run", str(file), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert result.stderr.startswith(f"{file}:11:5: sweep.parameters.controller.kq: expected "
                                    f"a parameter path of this experiment")
    assert not (tmp_path / "out").exists()


def test_sweep_serial_process_pool_and_dask_write_identical_variants_csv(tmp_path):
    # The executor only places work: each variant is drawn from (seed, index), so serial,
    # a pool of 2 and a Dask LocalCluster of 2 (loopback) write the same bytes.
    file = _write(tmp_path, MONTE_CARLO.replace("SAMPLES", "4").replace("duration: 3.0",
                                                                        "duration: 1.0"))
    texts = []
    for label, options in (("serial", ["--workers", "1"]), ("pool", ["--workers", "2"]),
                           ("dask", ["--dask-local", "2"])):
        out = tmp_path / f"out-{label}"
        result = runner.invoke(app, ["run", str(file), "--out", str(out), *options, "--quiet"])
        assert result.exit_code in (0, 1), result.output
        texts.append((out / "variants.csv").read_bytes())
    assert texts[0] == texts[1] == texts[2]
    assert len(texts[0].splitlines()) == 5


def test_sweep_variant_metrics_equal_ctrlrun_run_of_the_variant_file(tmp_path):
    experiment = load(_write(tmp_path, MONTE_CARLO.replace("SAMPLES", "3")))
    variant = plan_variants(experiment)[2]
    [outcome] = run_chunk([variant.experiment], [variant.index])
    file = _write(tmp_path, variant.experiment._source.text, "variant.yaml")
    result = runner.invoke(app, ["run", str(file), "--out", str(tmp_path / "one")])
    assert result.exit_code in (0, 1), result.output
    document = json.loads((tmp_path / "one" / "metrics.json").read_text(encoding="utf-8"))
    assert document["experiment_sha256"] == variant.sha256
    assert outcome.metrics.keys() == document["metrics"].keys()
    for name, value in document["metrics"].items():
        if value is None:  # undefined for this response (JSON null)
            assert outcome.metrics[name] is None, name
            continue
        expected = float(value) if isinstance(value, str) else value
        assert outcome.metrics[name] == pytest.approx(expected, rel=1e-12, abs=1e-12), name
    assert [c.passed for c in outcome.checks] == [c["passed"] for c in document["checks"]]


def _chunk_hashes(work: Path) -> list[str]:
    return [record["sha256"] for chunk in sorted(work.glob("chunk-*"))
            if (chunk / "outcomes.json").is_file()
            for record in json.loads((chunk / "outcomes.json").read_text(encoding="utf-8"))]


def test_sweep_resume_after_sigterm_runs_every_variant_exactly_once(tmp_path):
    file = _write(tmp_path, MONTE_CARLO.replace("SAMPLES", "8").replace(
        "duration: 3.0", "duration: 6.0"))
    out = tmp_path / "out"
    work = work_folder(out)
    command = [sys.executable, "-c", "from ctrlrun.cli import main; main()", "run", str(file),
               "--out", str(out), "--workers", "1", "--quiet"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not _chunk_hashes(work) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.02)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    done = _chunk_hashes(work)
    assert 0 < len(done) < 8
    assert not out.exists()
    first = {chunk.name: chunk.stat().st_mtime_ns for chunk in work.glob("chunk-*")}

    result = runner.invoke(app, ["run", str(file), "--out", str(out), "--workers", "1",
                                 "--resume", "--quiet"])
    assert result.exit_code in (0, 1), result.output
    hashes = _chunk_hashes(work)
    assert sorted(hashes) == sorted(v.sha256 for v in plan_variants(load(file)))
    assert len(set(hashes)) == len(hashes) == 8  # nothing repeated, nothing lost
    assert all(work.joinpath(name).stat().st_mtime_ns == mtime for name, mtime in first.items())

    fresh = tmp_path / "fresh"
    assert runner.invoke(app, ["run", str(file), "--out", str(fresh), "--workers", "1",
                               "--quiet"]).exit_code in (0, 1)
    assert (out / "variants.csv").read_bytes() == (fresh / "variants.csv").read_bytes()


def test_sweep_batch_row_takes_the_worst_variant_and_links_the_folder(tmp_path):
    folder = tmp_path / "exps"
    folder.mkdir()
    _write(folder, P_SWEEP)
    result = runner.invoke(app, ["batch", str(folder), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    [row] = json.loads((tmp_path / "out" / "index.json").read_text())["experiments"]
    assert (row["name"], row["status"], row["report"]) == ("p-sweep", "invalid", "p-sweep/")
    assert row["checks"] == [{"metric": "steady_state_value", "passed": False,
                              "passed_variants": 1, "variants": 3}]
    summary = json.loads((tmp_path / "out" / "p-sweep" / "sweep.json").read_text())
    assert summary["statuses"] == {"passed": 1, "failed check": 1, "invalid": 1,
                                   "run failed": 0}
    # --resume: the sweep takes its finished variants from its work folder, unchanged.
    work = work_folder(tmp_path / "out" / "p-sweep")
    kept = {chunk.name: chunk.stat().st_mtime_ns for chunk in work.glob("chunk-*")}
    again = runner.invoke(app, ["batch", str(folder), "--out", str(tmp_path / "out"),
                                "--resume"])
    assert again.exit_code == 2, again.output
    assert len(kept) == 2
    assert {c.name: c.stat().st_mtime_ns for c in work.glob("chunk-*")} == kept


def test_sweep_variant_travels_to_a_worker_as_its_data(tmp_path):
    """A shipped variant (a disturbance's model does not pickle) arrives in another
    process validated again from its source's data: the same experiment, the same hash."""
    import pickle

    from ctrlrun.sweep import _Shipped

    variant = plan_variants(load(_write(tmp_path, MONTE_CARLO.replace("SAMPLES", "2"))))[1]
    arrived = pickle.loads(pickle.dumps(_Shipped(variant.index, variant.experiment)))
    assert arrived.index == 1
    assert arrived.experiment.model_dump() == variant.experiment.model_dump()
    assert arrived.experiment._source.sha256 == variant.sha256


def test_sweep_chunks_never_reach_the_numpy_batch_axis():
    """With backend vm, a group of at least _BATCH_AXIS_FROM variants runs on the NumPy
    batch axis, equal to each loop's own VM run only to rounding: a sweep's fast-path
    chunks stay below it, so a variant's record never depends on the chunking (serial,
    pool and Dask write the same bytes)."""
    from ctrlrun.sim import batch_rollout
    from ctrlrun.sweep import BATCHED_CHUNK

    assert BATCHED_CHUNK < batch_rollout._BATCH_AXIS_FROM


def test_sweep_hands_its_variants_back_to_the_collector(tmp_path):
    """The planned variants are kept out of the cyclic collector's full passes during the
    sweep only: afterwards nothing stays frozen, even when a variant fails."""
    import gc

    from ctrlrun.sweep import run_sweep

    sweep = run_sweep(load(_write(tmp_path, P_SWEEP)), tmp_path / "out")
    # kp 1 fails its check, 5 passes, 1e200 is invalid
    assert [o.exit_code for o in sweep.outcomes] == [1, 0, 2]
    assert gc.get_freeze_count() == 0
