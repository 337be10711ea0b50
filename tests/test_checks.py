"""Declared checks against measured values: infinite and undefined metrics."""

import math

import numpy as np

from ctrlrun.checks import evaluate_checks
from ctrlrun.spec.experiment import Check


def _check(metric: str, **limits: float) -> Check:
    return Check.model_validate({"metric": metric, **limits})


def test_evaluate_checks_infinite_margin_passes_a_min():
    # Reference: DESIGN.md "Outputs": an infinite gain margin (no phase crossover) is
    # math.inf, larger than any finite minimum, and fails any finite maximum.
    results = evaluate_checks([_check("gain_margin_db", min=6.0),
                               _check("gain_margin_db", max=40.0)],
                              {"gain_margin_db": math.inf}, {})
    assert [r.passed for r in results] == [True, False]
    assert results[0].value == math.inf


def test_evaluate_checks_undefined_margin_fails_with_note():
    # None is undefined (e.g. no margin for an unstable loop), never read as infinite.
    (result,) = evaluate_checks([_check("phase_margin_deg", min=45.0)],
                                {"phase_margin_deg": None}, {})
    assert not result.passed
    assert result.value is None
    assert result.note == "undefined for this response"


def test_evaluate_checks_a_reason_fails_even_a_stability_check():
    # A Routh array that was not computed (long dead time, high degree, open loop) is a
    # failed routh_stable check with the reason, never a silent False.
    (result,) = evaluate_checks([_check("routh_stable")], {}, {"routh_stable": True},
                                {"routh_stable": "no feedback loop (open-loop experiment)"})
    assert not result.passed and result.value is None
    assert result.note == "no feedback loop (open-loop experiment)"


def test_evaluate_checks_shared_records_keep_their_own_values_and_types():
    # The records of checks without a measured number are built once and shared; each
    # must still carry exactly what a fresh CheckResult of its inputs would (reference:
    # CheckResult built by hand), its verdict's own type included (np.bool_ is not bool).
    from ctrlrun.result import CheckResult

    checks = [_check("closed_loop_stable"), _check("phase_margin_deg", min=45.0),
              _check("phase_margin_deg", min=30.0, max=90.0)]
    for verdict in (True, np.True_, False, None):
        stable, low, both = evaluate_checks(checks, {"phase_margin_deg": None},
                                            {"closed_loop_stable": verdict})
        assert stable == CheckResult("closed_loop_stable", bool(verdict), verdict)
        assert type(stable.value) is type(verdict)
        assert low == CheckResult("phase_margin_deg", False, None, 45.0, None,
                                  "undefined for this response")
        assert both == CheckResult("phase_margin_deg", False, None, 30.0, 90.0,
                                   "undefined for this response")
