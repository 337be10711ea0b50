"""Every example in experiments/ validates, runs and passes its own checks.

A sweep file runs every variant (a Monte Carlo with few samples, to stay fast): a grid
sweep passes when every variant passes its checks; a Monte Carlo, whose verdict is the
fraction of variants passing, when every variant ran (none invalid, none failed to run).
"""

from pathlib import Path

import pytest

from ctrlrun.pipeline import run
from ctrlrun.spec import load
from ctrlrun.sweep import run_sweep

EXAMPLES = sorted(Path(__file__).resolve().parents[1].glob("experiments/*.yaml"))
# Draws per Monte Carlo example in these tests (the files ask for many more).
TEST_SAMPLES = 6


def test_experiments_folder_is_not_empty():
    assert len(EXAMPLES) >= 6


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_experiments_example_runs_green(path, tmp_path):
    experiment = load(path)
    assert experiment.checks, "an example should declare at least one check"
    if experiment.sweep is not None:
        if experiment.sweep.samples:
            experiment = load(path, [f"sweep.samples={TEST_SAMPLES}"])
        sweep = run_sweep(experiment, tmp_path / experiment.name)
        allowed = (0, 1) if sweep.mode == "monte_carlo" else (0,)
        assert all(o.exit_code in allowed for o in sweep.outcomes), sweep.outcomes
        assert (tmp_path / experiment.name / "variants.csv").is_file()
        return
    result = run(experiment)
    failed = [c for c in result.checks if not c.passed]
    assert not failed, failed
    report = result.write_report(tmp_path / result.name)
    assert report.is_file()


def test_experiments_proportional_offset_is_kp_over_one_plus_kp(tmp_path):
    # Closed form: P control of 1/(s+1) settles at Kp/(1 + Kp) (final-value theorem),
    # for each Kp of the seed's study, run as the variants of one sweep.
    experiment = load(Path("experiments") / "p_first_order_sweep.yaml")
    sweep = run_sweep(experiment, tmp_path / "p")
    assert sweep.paths == ("controller.kp",)
    assert [values[0] for values in sweep.values] == [0.5, 1, 2, 5]
    for (kp,), outcome in zip(sweep.values, sweep.outcomes, strict=True):
        assert outcome.metrics["steady_state_value"] == pytest.approx(kp / (1 + kp), abs=1e-4)
