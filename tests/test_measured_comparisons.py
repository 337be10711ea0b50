"""The comparisons the experiment descriptions state, recomputed from both runs.

Sliding mode with sign against sat switching (control total variation, the chattering
measure, and the reaching time), and the cascade against one PID on the same load step
(IAE and peak |angle|). Each pair's numbers are this model's, printed to 3 significant
digits (``format_number``'s rounding); the issue's claims they illustrate: sat at least
10× less chattering than sign with the same reaching (the boundary layer only acts
inside |s| ≤ φ), and a cascade rejecting a load better than one loop.
"""

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from ctrlrun.pipeline import run
from ctrlrun.spec import load

FOLDER = Path(__file__).resolve().parents[1] / "experiments"


@cache
def _run(stem: str):
    return run(load(FOLDER / f"{stem}.yaml"))


def _text(value: float) -> str:
    return f"{value:.3g}" if abs(value) < 1e4 else f"{value:.0f}"


def _smc(stem: str) -> tuple[str, str]:
    result = _run(stem)
    return (_text(result.metrics["control_total_variation"]),
            f"{_text(result.metrics['reaching_time'])} s")


def _cascade(stem: str) -> tuple[str, str]:
    result = _run(stem)
    return _text(result.metrics["iae"]), _text(float(np.max(np.abs(result.timeseries["y"]))))


@pytest.mark.parametrize(("own", "other"), [("smc_seed_sat", "smc_seed_sign"),
                                            ("smc_seed_sign", "smc_seed_sat")])
def test_smc_descriptions_state_the_measured_contrast(own, other):
    description = " ".join(_run(own).resolved["description"].split())
    (tv, reach), (tv_other, reach_other) = _smc(own), _smc(other)
    assert (f"control total variation {tv} against {tv_other}" in description)
    assert f"reaching time {reach} against {reach_other}" in description
    sat, sign = (_run(s).metrics["control_total_variation"] for s in ("smc_seed_sat",
                                                                      "smc_seed_sign"))
    assert sign >= 10 * sat


@pytest.mark.parametrize(("own", "other"), [("dc_motor_load_cascade", "dc_motor_load_single_pid"),
                                            ("dc_motor_load_single_pid", "dc_motor_load_cascade")])
def test_cascade_descriptions_state_the_measured_contrast(own, other):
    description = " ".join(_run(own).resolved["description"].split())
    (iae, peak), (iae_other, peak_other) = _cascade(own), _cascade(other)
    assert f"IAE {iae} against {iae_other} rad·s" in description
    assert f"peak |angle| {peak} against {peak_other} rad" in description
    assert _run("dc_motor_load_cascade").metrics["iae"] < _run(
        "dc_motor_load_single_pid").metrics["iae"]
