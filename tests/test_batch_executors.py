"""`ctrlrun batch` on each executor: serial, a process pool and Dask give the same files.

References: the serial run of the same folder (every executor must give its index.json
and each metrics.json byte for byte: nothing in them depends on where a run went), and
the closed-form steady state kp/(1 + kp) of P control on 1/(s + 1). One Dask
LocalCluster (2 single-threaded workers, loopback only) serves the whole module.
"""

import json
import logging
import operator
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ctrlrun import executors
from ctrlrun.cli import app
from ctrlrun.errors import ExecutorError, OptionError
from ctrlrun.executors import Executor, choose_executor, run_tasks
from tests.test_batch import DIVERGING, INVALID, PASSING

distributed = pytest.importorskip("distributed")
runner = CliRunner()
ROOT = Path(__file__).parent.parent


@pytest.fixture(scope="module")
def cluster():
    """A 2-worker Dask LocalCluster on 127.0.0.1, for the module."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                  silence_logs=logging.ERROR) as local_cluster:
        yield local_cluster


@pytest.fixture(scope="module")
def scheduler(cluster):
    """The address of the module's cluster."""
    return cluster.scheduler_address


def _p_loops(folder: Path, gains: tuple[float, ...] = (1, 2, 5)) -> Path:
    """One P loop of 1/(s + 1) per gain, named p<kp>: the steady state is kp/(1 + kp)."""
    folder.mkdir()
    for kp in gains:
        (folder / f"p{kp}.yaml").write_text(
            PASSING.replace("name: passing", f"name: p{kp}").replace("kp: 2", f"kp: {kp}"),
            encoding="utf-8")
    return folder


def _batch(*args: str) -> tuple[int, str, str]:
    result = runner.invoke(app, ["batch", *args])
    return result.exit_code, result.stdout, result.stderr


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _outputs(out: Path) -> dict[str, bytes]:
    """index.json and every metrics.json of a batch folder, by relative path."""
    files = [out / "index.json", *sorted(out.glob("*/metrics.json"))]
    return {file.relative_to(out).as_posix(): file.read_bytes() for file in files}


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """A folder of three P loops and the outputs of its serial batch (the reference)."""
    root = tmp_path_factory.mktemp("serial")
    folder = _p_loops(root / "exps")
    code, stdout, stderr = _batch(str(folder), "--out", str(root / "out"), "--workers", "1")
    assert code == 0, stderr
    assert stdout.splitlines()[0] == "3 passed (serial)"
    outputs = _outputs(root / "out")
    rows = json.loads(outputs["index.json"])["experiments"]
    assert [row["name"] for row in rows] == ["p1", "p2", "p5"]
    for row, kp in zip(rows, (1, 2, 5), strict=True):
        assert row["metrics"]["steady_state_value"] == pytest.approx(kp / (1 + kp), abs=1e-3)
    return folder, outputs


@pytest.mark.parametrize(("options", "where"), [
    (["--workers", "2"], "process pool of 2"), (["--dask", "SCHEDULER"], "Dask at SCHEDULER")])
def test_pool_and_dask_write_the_serial_index_and_metrics(tmp_path, serial, scheduler, options,
                                                          where):
    folder, reference = serial
    options = [option.replace("SCHEDULER", scheduler) for option in options]
    code, stdout, stderr = _batch(str(folder), "--out", str(tmp_path / "out"), *options)
    assert code == 0, stderr
    assert stdout.splitlines()[0] == f"3 passed ({where.replace('SCHEDULER', scheduler)})"
    # Byte for byte: index.json and the three metrics.json (no field differs).
    outputs = _outputs(tmp_path / "out")
    assert len(outputs) == 4
    assert outputs == reference


def test_valid_invalid_and_diverging_on_dask_give_three_rows_and_exit_2(tmp_path, scheduler):
    folder = tmp_path / "exps"
    folder.mkdir()
    for stem, text in (("a_valid", PASSING), ("b_invalid", INVALID),
                       ("c_diverging", DIVERGING)):
        (folder / f"{stem}.yaml").write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    code, _, stderr = _batch(str(folder), "--out", str(out), "--dask", scheduler, "--quiet")
    assert code == 2  # invalid (2) beats run failed (3)
    rows = json.loads((out / "index.json").read_text(encoding="utf-8"))["experiments"]
    assert [(row["name"], row["status"], row["exit_code"]) for row in rows] == [
        ("passing", "passed", 0), (None, "invalid", 2), ("diverging", "run failed", 3)]
    where = f"{folder / 'b_invalid.yaml'}:4:25: controller.kp: expected a valid number"
    assert where in stderr
    assert where in (out / "index.md").read_text(encoding="utf-8")
    assert "simulation diverged at t = " in stderr
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["passing"]


def test_unreachable_scheduler_fails_fast_with_exit_3(tmp_path, monkeypatch):
    monkeypatch.setattr(executors, "CONNECT_TIMEOUT", 1.0)
    address = f"tcp://127.0.0.1:{_free_port()}"
    start = time.perf_counter()
    code, _, stderr = _batch(str(_p_loops(tmp_path / "exps", (2,))), "--out",
                             str(tmp_path / "out"), "--dask", address, "--quiet")
    assert time.perf_counter() - start < 8
    assert code == 3
    assert f"error: cannot reach the Dask scheduler at {address} within 1 s" in stderr
    assert "Traceback" not in stderr
    assert not (tmp_path / "out" / "p2").exists()


def test_malformed_scheduler_address_is_exit_2(tmp_path):
    code, _, stderr = _batch(str(_p_loops(tmp_path / "exps", (2,))), "--out",
                             str(tmp_path / "out"), "--dask", "nonsense", "--quiet")
    assert code == 2
    assert "--dask nonsense: missing port number in address 'nonsense'" in stderr


def test_dask_missing_is_exit_2_before_anything_runs(tmp_path, monkeypatch):
    # A None entry in sys.modules makes ``import distributed`` raise ImportError.
    monkeypatch.setitem(sys.modules, "distributed", None)
    for option in (["--dask", "tcp://127.0.0.1:8786"], ["--dask-local", "2"]):
        code, _, stderr = _batch(str(_p_loops(tmp_path / option[0], (2,))), "--out",
                                 str(tmp_path / "out"), *option)
        assert code == 2
        assert f"{option[0]} needs Dask, which is not installed: pip install 'ctrlrun[dask]'" \
            in stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("options", [["--workers", "2", "--dask", "tcp://127.0.0.1:8786"],
                                     ["--dask", "tcp://127.0.0.1:8786", "--dask-local", "2"],
                                     ["--workers", "1", "--dask-local", "2"]])
def test_execution_options_exclude_each_other(tmp_path, options):
    code, _, stderr = _batch(str(_p_loops(tmp_path / "exps", (2,))), "--out",
                             str(tmp_path / "out"), *options)
    assert code == 2
    assert f"{options[0]} and {options[2]} exclude each other: give one of them" in stderr
    assert not (tmp_path / "out").exists()


def test_choose_executor_defaults_to_a_pool_of_all_cores():
    assert choose_executor(None, None, None) == Executor(os.cpu_count() or 1)
    assert choose_executor(3, None, None).label == "process pool of 3"
    assert choose_executor(1, None, None).label == "serial"
    assert choose_executor(None, None, 2).label == "Dask LocalCluster of 2"
    with pytest.raises(OptionError):
        choose_executor(2, None, 2)


def test_dask_local_cluster_runs_equal_tasks_each_once_by_index():
    """Equal tasks are not merged (pure=False): every index gets its own result."""
    results: list[tuple[int, int]] = []
    run_tasks(operator.neg, [1, 1, 2, 3, 3], Executor(dask_local=2),
              lambda i, r: results.append((i, r)), chunk_size=1)
    assert sorted(results) == [(0, -1), (1, -1), (2, -2), (3, -3), (4, -3)]


@pytest.mark.parametrize("chunk_size", [None, 3])
def test_pool_hands_back_every_result_by_index(chunk_size):
    """40 tasks in automatic chunks (5 each for 2 workers) or in chunks of 3 (the last of 1)."""
    results: list[tuple[int, int]] = []
    run_tasks(operator.neg, list(range(40)), Executor(2), lambda i, r: results.append((i, r)),
              chunk_size)
    assert sorted(results) == [(i, -i) for i in range(40)]


def test_a_dying_pool_worker_is_an_executor_error():
    with pytest.raises(ExecutorError, match=r"a worker process died .* in the process pool of 2"):
        run_tasks(os._exit, [3, 3], Executor(2), lambda i, r: None)


def test_batch_killed_by_sigterm_then_resumed_runs_each_experiment_once(tmp_path):
    # Long enough runs (20 000 samples each) that the kill lands mid-batch.
    folder = tmp_path / "exps"
    folder.mkdir()
    for kp in (1, 2, 5):
        (folder / f"p{kp}.yaml").write_text(
            PASSING.replace("name: passing", f"name: p{kp}").replace("kp: 2", f"kp: {kp}")
            .replace("simulation: {duration: 5.0, dt: 0.01}",
                     "simulation: {duration: 20.0, dt: 0.001}"), encoding="utf-8")
    out = tmp_path / "out"
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    process = subprocess.Popen(
        [sys.executable, "-c", "from ctrlrun.cli import main; main()", "batch", str(folder),
         "--out", str(out), "--workers", "1", "--quiet"],
        env=environment, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not any(out.glob("p*")) and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr.decode()
    assert b"interrupted" in stderr
    # Only whole report folders (each with its manifest); no temporary folder, no index.
    done = sorted(p.name for p in out.iterdir())
    assert 1 <= len(done) < 3 and all(name.startswith("p") for name in done), done
    assert all((out / name / ".ctrlrun-manifest.json").is_file() for name in done)
    first = {name: (out / name / "metrics.json").stat() for name in done}

    code, _, stderr = _batch(str(folder), "--out", str(out), "--workers", "1", "--resume",
                             "--quiet")
    assert code == 0, stderr
    # The folders written before the kill were recognised by hash, not written again.
    for name, stat in first.items():
        again = (out / name / "metrics.json").stat()
        assert (again.st_ino, again.st_mtime_ns) == (stat.st_ino, stat.st_mtime_ns)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "index.json", "index.md", "p1", "p2", "p5"]
    code, _, _ = _batch(str(folder), "--out", str(tmp_path / "whole"), "--workers", "1",
                        "--quiet")
    assert code == 0
    assert _outputs(out) == _outputs(tmp_path / "whole")


def test_a_dying_dask_worker_is_an_executor_error(cluster):
    """Last in the module: the killed worker is restarted by its nanny afterwards."""
    allowed = cluster.scheduler.allowed_failures
    cluster.scheduler.allowed_failures = 0  # no retry on another worker
    try:
        with pytest.raises(ExecutorError, match=r"Dask workers died running task 1 of 1 "
                                                r"\(Dask at tcp://127\.0\.0\.1:"):
            run_tasks(os._exit, [3], Executor(dask_address=cluster.scheduler_address),
                      lambda i, r: None)
    finally:
        cluster.scheduler.allowed_failures = allowed
