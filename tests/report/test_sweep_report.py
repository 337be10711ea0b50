"""The sweep report: verdict, worst variant, tables and figures of a hand-built sweep.

Reference: a proportional gain K on G(s) = 1/(s + 1) from rest, unit step. The closed
loop K/(s + 1 + K) gives y = K/(1+K)·(1 − e^{−(1+K)t}), so (closed forms)
settling_time = ln 50/(1+K) (rise_time ln 9/(1+K));
L = K/(s + 1) crosses |L| = 1 at ω = √(K² − 1) for K > 1, phase margin
180° − atan(√(K² − 1)); for K ≤ 1 there is no crossover, the margin is infinite.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ctrlrun.report.sweep_figures import MAX_CURVES, response_envelope, responses_figure
from ctrlrun.report.sweep_report import (
    MAX_FAILURE_ROWS,
    build_sweep_report,
    rank_variants,
    render_sweep_markdown,
)
from ctrlrun.result import CheckResult, SweepResult, VariantOutcome

T = np.linspace(0.0, 5.0, 501)
GAINS = (0.5, 1.0, 2.0, 5.0, 10.0)
SETTLING_MAX = 1.0  # s: held for K ≥ ln 50 − 1 ≈ 2.91, so by K = 5 and 10 only


def _phase_margin(gain: float) -> float:
    return math.inf if gain <= 1.0 else 180.0 - math.degrees(math.atan(math.sqrt(gain**2 - 1)))


def _ran(index: int, gain: float) -> VariantOutcome:
    settling = math.log(50.0) / (1 + gain)
    metrics = {"settling_time": settling, "phase_margin_deg": _phase_margin(gain),
               "delay_margin_s": None}
    check = CheckResult("settling_time", settling <= SETTLING_MAX, settling, max=SETTLING_MAX)
    y = gain / (1 + gain) * (1 - np.exp(-(1 + gain) * T))
    return VariantOutcome(index, 0 if check.passed else 1, metrics, (check,), t=T, y=y)


def _sweep(outcomes: tuple[VariantOutcome, ...], values: tuple[tuple[float, ...], ...],
           mode: str = "product") -> SweepResult:
    return SweepResult("kp_study", "experiments/kp_study.yaml", "ab" * 32, mode,
                       ("controller.kp",), values, outcomes, output_unit="m",
                       versions={"ctrlrun": "0.test"})


@pytest.fixture(scope="module")
def sweep() -> SweepResult:
    """Five gains that ran, one variant that failed to run, one invalid."""
    outcomes = (*(_ran(i, k) for i, k in enumerate(GAINS)),
                VariantOutcome(5, 3, error="diverged at t = 0.12 s"),
                VariantOutcome(6, 2, error="exp.yaml:4:7: controller.kp: expected ≥ 0 | got -3"))
    return _sweep(outcomes, (*((k,) for k in GAINS), (40.0,), (-3.0,)))


@pytest.fixture(scope="module")
def report(sweep, tmp_path_factory) -> tuple[str, object]:
    folder = tmp_path_factory.mktemp("sweep")
    build_sweep_report(sweep, folder)
    return (folder / "report.md").read_text(encoding="utf-8"), folder


def _table_rows(text: str, heading: str) -> list[list[str]]:
    """Cells of the first table under ``heading``."""
    section = text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("|")]
    return [[cell.strip() for cell in row.strip("|").split(" | ")] for row in rows[2:]]


def test_sweep_report_verdict_counts_the_variants_that_held(report):
    text, _ = report
    # settling_time ≤ 1 s holds for K = 5, 10: 2 of 7 (28.57 %). The invalid variant is
    # the worst (exit 2 outranks 3 and 1), named with its value and first error line.
    first = text.splitlines()[2]
    assert first.startswith("❌ **`settling_time` ≤ 1: held in 2 of 7 variants (28.57 %)**")
    assert first.endswith("; worst: variant 6 (`controller.kp` = -3), invalid: exp.yaml:4:7: "
                          "controller.kp: expected ≥ 0 | got -3.")


def test_sweep_report_worst_among_variants_that_ran_violates_most():
    # K = 0.5 settles at ln 50/1.5 = 2.608 s: 161 % over the 1 s limit, the largest.
    outcomes = tuple(_ran(i, k) for i, k in enumerate(GAINS))
    assert rank_variants(outcomes)[:3] == [0, 1, 2]


def test_sweep_report_worst_of_all_passing_has_least_margin():
    # All pass a 3 s limit; the least margin is K = 0.5's (2.608 s of 3 s).
    outcomes = tuple(VariantOutcome(o.index, 0, o.metrics,
                                    (CheckResult("settling_time", True,
                                                 o.metrics["settling_time"], max=3.0),),
                                    t=o.t, y=o.y)
                     for o in (_ran(i, k) for i, k in enumerate(GAINS)))
    first = render_sweep_markdown(_sweep(outcomes, tuple((k,) for k in GAINS)), {}
                                  ).splitlines()[2]
    settling = math.log(50.0) / 1.5
    assert first == ("✅ **`settling_time` ≤ 3: held in 5 of 5 variants (100 %)**; worst: "
                     f"variant 0 (`controller.kp` = 0.5) with `settling_time` = "
                     f"{settling:.4g} s (limit ≤ 3).")


def test_sweep_report_checks_table_counts(report):
    text, _ = report
    assert _table_rows(text, "Checks") == [["`settling_time`", "≤ 1", "2", "3", "2", "28.57 %"]]


def test_sweep_report_statistics_match_numpy(report):
    text, _ = report
    rows = {row[0]: row[1:] for row in _table_rows(text, "Metrics")}
    gains = np.array(GAINS)
    # numpy on the closed forms over the 5 variants that ran (4 significant digits).
    settling = np.log(50.0) / (1 + gains)
    assert rows["`settling_time` (s)"] == [
        "5", "0", "0", f"{settling.min():.4g}", f"{np.median(settling):.4g}",
        f"{settling.max():.4g}"]
    # Phase margin: ∞ for K = 0.5 and 1, finite for 2, 5, 10 (120°, 101.5°, 95.74°).
    margins = np.array([_phase_margin(k) for k in GAINS[2:]])
    assert rows["`phase_margin_deg` (°)"] == [
        "3", "2", "0", f"{margins.min():.4g}", f"{np.median(margins):.4g}",
        f"{margins.max():.4g}"]
    assert rows["`delay_margin_s` (s)"] == ["0", "0", "5", "—", "—", "—"]


def test_sweep_report_monte_carlo_adds_mean_and_std():
    gains = np.array(GAINS)
    outcomes = tuple(_ran(i, k) for i, k in enumerate(GAINS))
    text = render_sweep_markdown(_sweep(outcomes, tuple((k,) for k in GAINS), "monte_carlo"), {})
    rows = {row[0]: row[1:] for row in _table_rows(text, "Metrics")}
    settling = np.log(50.0) / (1 + gains)
    assert rows["`settling_time` (s)"][-2:] == [f"{settling.mean():.4g}",
                                                f"{settling.std(ddof=1):.4g}"]


def test_sweep_report_failures_worst_first(report):
    text, _ = report
    rows = _table_rows(text, "Failures")
    assert [row[:3] for row in rows] == [["6", "-3", "invalid"], ["5", "40", "run failed"],
                                         ["0", "0.5", "failed check"],
                                         ["1", "1", "failed check"], ["2", "2", "failed check"]]
    # The | of the error is escaped; a failed check says its value and limit.
    assert rows[0][3] == "exp.yaml:4:7: controller.kp: expected ≥ 0 \\| got -3"
    assert rows[2][3] == f"settling_time = {math.log(50.0) / 1.5:.4g} s (limit ≤ 1)"


def test_sweep_report_failures_table_is_bounded(tmp_path):
    # No variant ran: the report still builds (no figure but the note).
    count = MAX_FAILURE_ROWS + 7
    outcomes = tuple(VariantOutcome(i, 3, error="diverged") for i in range(count))
    build_sweep_report(_sweep(outcomes, tuple((float(i),) for i in range(count))), tmp_path)
    text = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert list((tmp_path / "figures").iterdir()) == []
    assert len(_table_rows(text, "Failures")) == MAX_FAILURE_ROWS
    assert "… and 7 more: every variant is a row of [variants.csv](variants.csv)." in text
    assert "_No variant recorded a response._" in text


def test_sweep_report_figures_exist_and_are_linked(report):
    text, folder = report
    # delay_margin_s is undefined everywhere: no figure, and the report says so.
    expected = ["responses", *(f"{kind}_{metric}" for kind in ("histogram", "parameters")
                               for metric in ("settling_time", "phase_margin_deg"))]
    assert sorted(p.stem for p in (folder / "figures").iterdir()) == sorted(expected)
    for stem in expected:
        file = folder / "figures" / f"{stem}.png"
        assert file.stat().st_size > 1000
        assert f"](figures/{stem}.png)" in text
    assert "Not drawn (no finite value in any variant): `delay_margin_s`." in text


def test_sweep_report_overlay_skips_variants_without_response(sweep):
    fig = responses_figure(sweep, worst=0)
    ax = fig.get_axes()[0]
    # 5 responses, then the first again (bold) and the worst (K = 0.5 is the first: once).
    assert len(ax.get_lines()) == 6
    legend = [text.get_text() for text in ax.get_legend().get_texts()]
    assert legend == ["min–max envelope of 5 variants", "each variant",
                      "variant 0 (first, worst)"]
    assert ax.get_ylabel() == "Output y (m)"


def test_sweep_report_envelope_interpolates_differing_grids():
    # y = t on [0, 1] (11 samples) and y = 2t on [0, 2] (5 samples): on the common grid
    # of 11 samples over [0, 2], min = t and max = 2t up to 1 s, only 2t after.
    a = np.linspace(0.0, 1.0, 11)
    b = np.linspace(0.0, 2.0, 5)
    grid, low, high = response_envelope([VariantOutcome(0, 0, t=a, y=a),
                                         VariantOutcome(1, 0, t=b, y=2 * b)])
    np.testing.assert_allclose(grid, np.linspace(0.0, 2.0, 11))
    np.testing.assert_allclose(low, np.where(grid <= 1.0, grid, 2 * grid), atol=1e-12)
    np.testing.assert_allclose(high, 2 * grid, atol=1e-12)


def test_sweep_report_ten_thousand_variants_draws_a_bounded_overlay(tmp_path):
    # Monte Carlo over K ~ U(2, 10): the envelope is the responses of the extreme gains
    # (y rises faster and higher with K), and at most MAX_CURVES + 2 curves are drawn.
    count = 10_000
    gains = np.random.default_rng(0).uniform(2.0, 10.0, count)
    t = np.linspace(0.0, 2.0, 201)
    ys = (gains / (1 + gains))[:, None] * (1 - np.exp(-(1 + gains)[:, None] * t))
    outcomes = tuple(
        VariantOutcome(i, 0, {"rise_time": math.log(9.0) / (1 + k), "gain_margin": math.inf},
                       (CheckResult("rise_time", True, math.log(9.0) / (1 + k), max=1.0),),
                       t=t, y=ys[i]) for i, k in enumerate(gains))
    sweep = _sweep(outcomes, tuple((float(k),) for k in gains), "monte_carlo")
    low_gain = int(np.argmin(gains))
    fig = responses_figure(sweep, worst=low_gain)
    assert len(fig.get_axes()[0].get_lines()) <= MAX_CURVES + 2
    _, low, high = response_envelope(outcomes)
    np.testing.assert_allclose(low, ys[np.argmin(gains)], atol=1e-12)
    np.testing.assert_allclose(high, ys[np.argmax(gains)], atol=1e-12)
    build_sweep_report(sweep, tmp_path)
    text = (tmp_path / "report.md").read_text(encoding="utf-8")
    # The worst passing variant has the least margin: the smallest gain, slowest rise.
    assert text.splitlines()[2].startswith(
        f"✅ **`rise_time` ≤ 1: held in 10000 of 10000 variants (100 %)**; worst: variant "
        f"{low_gain} (`controller.kp` = {gains[low_gain]:.4g})")
    assert "Not drawn (no finite value in any variant): `gain_margin`." in text


def _two_checks(outcome: VariantOutcome, stable: bool = True) -> VariantOutcome:
    """``outcome`` checked also for phase_margin_deg ≥ 100 and closed-loop stability."""
    margin = outcome.metrics["phase_margin_deg"]
    checks = (*outcome.checks, CheckResult("phase_margin_deg", margin >= 100.0, margin, min=100.0),
              CheckResult("closed_loop_stable", stable, stable))
    return VariantOutcome(outcome.index, 0 if all(c.passed for c in checks) else 1,
                          outcome.metrics, checks, t=outcome.t, y=outcome.y)


def test_sweep_report_several_checks_verdict_and_table():
    # Only K = 5 holds both (settling 0.652 s ≤ 1, margin 101.5° ≥ 100); K = 10 misses
    # the margin (95.74°). Largest relative violation: K = 0.5's settling, (2.608 − 1)/1,
    # beyond K = 10's margin, (100 − 95.74)/100.
    outcomes = tuple(_two_checks(_ran(i, k)) for i, k in enumerate(GAINS))
    text = render_sweep_markdown(_sweep(outcomes, tuple((k,) for k in GAINS)), {})
    assert text.splitlines()[2] == (
        "❌ **All 3 checks held in 1 of 5 variants (20 %)**; worst: variant 0 "
        f"(`controller.kp` = 0.5) with `settling_time` = {math.log(50.0) / 1.5:.4g} s "
        "(limit ≤ 1).")
    assert _table_rows(text, "Checks") == [
        ["`settling_time`", "≤ 1", "2", "3", "0", "40 %"],
        ["`phase_margin_deg`", "≥ 100", "4", "1", "0", "80 %"],
        ["`closed_loop_stable`", "stable", "5", "0", "0", "100 %"],
        ["all checks", "", "1", "4", "0", "20 %"]]


def test_sweep_report_failed_verdict_without_value_is_the_worst_violation():
    # A false stability verdict has no relative amount: it counts as violated without
    # bound, so K = 10 (unstable here) outranks K = 0.5's 161 % settling excess.
    outcomes = tuple(_two_checks(_ran(i, k), stable=k != 10.0) for i, k in enumerate(GAINS))
    assert rank_variants(outcomes)[0] == 4
    text = render_sweep_markdown(_sweep(outcomes, tuple((k,) for k in GAINS)), {})
    assert text.splitlines()[2].endswith(
        "worst: variant 4 (`controller.kp` = 10) with `closed_loop_stable` = false "
        "(limit stable).")
