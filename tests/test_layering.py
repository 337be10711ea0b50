"""Layer boundaries: what each entry point may not import (checked in fresh processes)."""

import subprocess
import sys

import pytest

HEAVY = ("control", "cvxpy", "casadi", "matplotlib", "scipy", "numpy")

CASES = [
    # The language knows nothing of numerics.
    ("ctrlrun.spec", HEAVY),
    ("ctrlrun.errors", HEAVY),
    # `ctrlrun validate` and `--help` must start fast.
    ("ctrlrun.cli", HEAVY),
    # Compute layers never draw.
    ("ctrlrun.pipeline", ("matplotlib", "cvxpy", "casadi", "typer", "rich")),
    ("ctrlrun.batched", ("matplotlib", "cvxpy", "casadi", "typer", "rich")),
    ("ctrlrun.analysis.stepinfo", ("matplotlib", "scipy", "control")),
    ("ctrlrun.sim.engine", ("matplotlib", "casadi", "typer", "rich")),
    # Writing single files does not pull in plotting.
    ("ctrlrun.report", ("matplotlib",)),
    # `analyze --json` stays light: no python-control, plotting, solvers or scipy.signal.
    ("ctrlrun.analyze", ("control", "matplotlib", "casadi", "cvxpy", "scipy.signal")),
    ("ctrlrun.tuning.tuner", ("matplotlib", "typer", "rich", "control")),
]


@pytest.mark.parametrize(("module", "absent"), CASES, ids=[c[0] for c in CASES])
def test_layering_import_leaves_heavy_modules_unloaded(module, absent):
    code = (
        f"import sys, {module}\n"
        f"loaded = [m for m in {absent!r} if m in sys.modules]\n"
        "print(','.join(loaded))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_layering_validate_command_imports_no_numerics(tmp_path):
    code = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from ctrlrun.cli import app\n"
        "r = CliRunner().invoke(app, ['validate', 'experiments/oven_pid.yaml'])\n"
        "assert r.exit_code == 0, r.output\n"
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
