"""Sweep fast path: a Monte Carlo of the seed PID loop, variants per second.

The loop of experiments/pid_mass_spring_damper.yaml (m = 1 kg, b = 0.5 N·s/m, k = 2 N/m;
PID kp = 15, ki = 8, kd = 3, derivative on the measurement filtered with Tf = 0.01 s,
±100 N with conditional integration, 1 kHz; unit step, 5 N load step at 4 s), run for
5 s at 1 kHz (5001 samples), with m, b and k each drawn uniform within ±20 % of nominal
(seed 0). Every variant gets its metrics and the file's six checks. Three ways, in one
process:

* ctrlrun: ``batched_outcomes`` from validated experiments — the variants compiled
  together, one batched rollout (the engine's period on a NumPy batch axis, the file's
  ``simulation.backend: vm``; or with ``backend: c`` all variants through one
  lane-batched C loop of the structure, its library in a temporary cache), the sampled
  loops' stability, loop models, margins and step metrics on the variant axis, then per
  variant exactly what ``ctrlrun run`` reports (metrics and checks);
* (a) python-control, per variant: ``sample_system`` (ZOH) of m s² + b s + k, a Python
  loop of the same discrete PID over the 5000 steps, ``step_info``-style overshoot from
  the samples, and ``stability_margins`` of C(z)·G(z);
* (b) a hand-vectorised NumPy batch of the same loop written here: batched ZOH by
  ``scipy.linalg.expm`` of the stacked block matrices, the PID and plant over (variants,)
  arrays, overshoot and margins on a frequency grid refined by bisection, all variants
  at once.

Answers are checked to agree first (outputs to 1e-9, overshoot to 1e-9, phase and gain
margins to 1e-6 relative), then variants per second are printed, and ratios taken in
paired rounds (``timing.paired_ratios``) so that both sides see the same load. Peer (a)
is timed on the first ``--slow`` variants (it is per variant: its rate does not depend
on how many).

Last, the process pool's scaling from 1 to 2 workers on variants the fast path cannot
take (``bench_batch_pool.pool_scaling``: a nonlinear plant), target ≥ 1.7×.

Run: .venv/bin/python benchmarks/bench_batch.py [--variants 1000] [--slow 50] [--rounds 3]
[--pool-variants 40]
"""

from __future__ import annotations

import argparse
import copy
import gc
import math
import os
import platform
import tempfile
import time
import warnings
from datetime import date

# One BLAS thread: on a shared 2-core machine OpenBLAS's threads turn a 3×3 expm from
# microseconds into milliseconds (measured: 20 ms a call, most of a variant's cost).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("CTRLRUN_CACHE_DIR", tempfile.mkdtemp(prefix="ctrlrun-bench-"))

import control
import numpy as np
import scipy
from bench_batch_pool import cpu_ceiling, pool_scaling
from scipy.linalg import expm
from timing import paired_ratios

import ctrlrun
from ctrlrun.batched import batched_outcomes
from ctrlrun.spec import Experiment, load

H, DURATION, LOAD_AT, LOAD = 0.001, 5.0, 4.0, 5.0
KP, KI, KD, TF, LIMIT = 15.0, 8.0, 3.0, 0.01, 100.0
NOMINAL = {"m": 1.0, "b": 0.5, "k": 2.0}
N_STEPS = round(DURATION / H)
T = np.arange(N_STEPS + 1) * H
WINDOW = round(LOAD_AT / H)  # the setpoint step's window: [0, 4) s


def variants(count: int, backend: str = "vm") -> tuple[list[Experiment], np.ndarray]:
    """The Monte Carlo: validated experiments and their (m, b, k) rows."""
    base = load("experiments/pid_mass_spring_damper.yaml").model_dump(mode="json",
                                                                       exclude_none=True)
    base["simulation"].update(duration=DURATION, backend=backend)
    rng = np.random.default_rng(0)
    params = np.array([[NOMINAL[p] for p in "mbk"]]) * rng.uniform(0.8, 1.2, (count, 3))
    experiments = []
    for m, b, k in params:
        data = copy.deepcopy(base)
        data["plant"]["params"] = {"m": m, "b": b, "k": k}
        experiments.append(Experiment.model_validate(data))
    return experiments, params


def zoh(m: float, b: float, k: float) -> tuple[np.ndarray, np.ndarray]:
    """python-control's ZOH of 1/(m s² + b s + k) at H, as (Φ, Γ) of x = [position, velocity]."""
    plant = control.ss([[0.0, 1.0], [-k / m, -b / m]], [[0.0], [1.0 / m]], [[1.0, 0.0]], 0.0)
    sampled = control.sample_system(plant, H, method="zoh")
    return np.asarray(sampled.A), np.asarray(sampled.B)[:, 0]


def controller_z() -> control.TransferFunction:
    """C(z) of pid.py's law from y to u: forward-Euler integral, filtered backward difference."""
    z = control.tf([1.0, 0.0], [1.0], H)
    return KP + KI * H / (z - 1) + KD * (z - 1) / ((TF + H) * z - TF)


def python_control_variant(m: float, b: float, k: float) -> tuple[np.ndarray, float, float, float]:
    """(a) One variant: the Python loop's y, overshoot (%), phase margin (deg), gain margin."""
    Phi, Gamma = zoh(m, b, k)
    p11, p12, p21, p22 = (float(v) for v in Phi.ravel())
    g1, g2 = float(Gamma[0]), float(Gamma[1])
    a, g = TF / (TF + H), KD / (TF + H)
    x1 = x2 = integral = d = 0.0
    ed_prev = 0.0
    y = [0.0] * (N_STEPS + 1)
    for n in range(N_STEPS + 1):
        y[n] = x1
        e, ed = 1.0 - x1, -x1
        d = a * d + g * (ed - ed_prev)
        ed_prev = ed
        v = KP * e + integral + d
        u = min(max(v, -LIMIT), LIMIT)
        increment = KI * H * e
        if not ((v > LIMIT and increment > 0) or (v < -LIMIT and increment < 0)):
            integral += increment
        u += LOAD if n >= WINDOW else 0.0
        x1, x2 = p11 * x1 + p12 * x2 + g1 * u, p21 * x1 + p22 * x2 + g2 * u
    window = np.array(y[:WINDOW])
    overshoot = 100.0 * (window.max() - window[-1]) / window[-1]
    plant = control.tf(control.ss(Phi, Gamma[:, None], [[1.0, 0.0]], 0.0, H))
    with warnings.catch_warnings():  # its 'poly' method falls back to 'frd' here, and says so
        warnings.simplefilter("ignore", UserWarning)
        gm, pm, *_ = control.stability_margins(controller_z() * plant)
    return np.array(y), overshoot, pm, gm


def numpy_batch(params: np.ndarray, with_margins: bool = True
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(b) Every variant at once: y (variants, samples), overshoot, PM (deg), GM; (b′)
    without the margins (None): the rollout and the overshoot alone."""
    m, b, k = params.T
    n = m.size
    block = np.zeros((n, 3, 3))
    block[:, 0, 1] = H
    block[:, 1, 0], block[:, 1, 1], block[:, 1, 2] = -k / m * H, -b / m * H, H / m
    E = expm(block)
    p11, p12, p21, p22 = E[:, 0, 0], E[:, 0, 1], E[:, 1, 0], E[:, 1, 1]
    g1, g2 = E[:, 0, 2], E[:, 1, 2]
    a, g = TF / (TF + H), KD / (TF + H)
    x1, x2, integral, d, ed_prev = (np.zeros(n) for _ in range(5))
    y = np.empty((N_STEPS + 1, n))
    for step in range(N_STEPS + 1):
        y[step] = x1
        e = 1.0 - x1
        d = a * d + g * (-x1 - ed_prev)
        ed_prev = -x1
        v = KP * e + integral + d
        u = np.clip(v, -LIMIT, LIMIT)
        increment = KI * H * e
        held = ((v > LIMIT) & (increment > 0)) | ((v < -LIMIT) & (increment < 0))
        integral = integral + np.where(held, 0.0, increment)
        if step >= WINDOW:
            u = u + LOAD
        x1, x2 = p11 * x1 + p12 * x2 + g1 * u, p21 * x1 + p22 * x2 + g2 * u
    window = y[:WINDOW]
    overshoot = 100.0 * (window.max(axis=0) - window[-1]) / window[-1]
    if not with_margins:
        return y.T, overshoot, None, None
    pm, gm = _grid_margins(p11, p12, p21, p22, g1, g2)
    return y.T, overshoot, pm, gm


def _grid_margins(p11, p12, p21, p22, g1, g2) -> tuple[np.ndarray, np.ndarray]:
    """Phase and gain margins of C(z)·G(z) per variant: first sign change of ln|L| and of
    Im L (with Re L < 0) on a log grid up to π/H, each refined by 60 bisections."""

    def loop(w: np.ndarray) -> np.ndarray:
        z = np.exp(1j * w * H)
        plant = ((z - p22) * g1 + p12 * g2) / ((z - p11) * (z - p22) - p12 * p21)
        return (KP + KI * H / (z - 1) + KD * (z - 1) / ((TF + H) * z - TF)) * plant

    grid = np.geomspace(1e-2, math.pi / H * (1 - 1e-12), 3000)[:, None]
    values = loop(grid)

    def refine(f, inside: np.ndarray) -> np.ndarray:
        first = np.argmax(inside[:-1] & (np.sign(f(values[:-1])) != np.sign(f(values[1:]))), 0)
        lo, hi = grid[first, 0].copy(), grid[first + 1, 0].copy()
        sign_lo = np.sign(f(loop(lo)))
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            left = np.sign(f(loop(mid))) == sign_lo
            lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
        return 0.5 * (lo + hi)

    gain_w = refine(lambda v: np.log(np.abs(v)), np.ones(values.shape, bool))
    phase_w = refine(lambda v: v.imag, values.real < 0)
    pm = 180.0 + np.degrees(np.angle(loop(gain_w)))
    return pm, 1.0 / np.abs(loop(phase_w))


def ctrlrun_batch(experiments: list[Experiment]) -> tuple[np.ndarray, np.ndarray,
                                                          np.ndarray, np.ndarray]:
    """ctrlrun's fast path: y, overshoot, PM and GM of each variant from its outcome."""
    outcomes = batched_outcomes(experiments)
    assert all(o is not None for o in outcomes), "the Monte Carlo must take the fast path"
    metrics = [o.metrics for o in outcomes]
    return (np.array([o.y for o in outcomes]),
            *(np.array([row[name] for row in metrics])
              for name in ("overshoot_percent", "phase_margin_deg", "gain_margin")))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--variants", type=int, default=1000)
    parser.add_argument("--slow", type=int, default=50, help="variants timed for peer (a)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--pool-variants", type=int, default=40,
                        help="nonlinear variants for the process-pool scaling")
    args = parser.parse_args()
    experiments, params = variants(args.variants)
    compiled, _ = variants(args.variants, "c")
    # As run_sweep does once its variants are planned: the thousands of validated
    # experiments, alive throughout, left out of the cyclic collector's full passes.
    gc.freeze()
    slow = params[: args.slow]

    ours = ctrlrun_batch(experiments)
    for got, expected in zip(ctrlrun_batch(compiled), ours, strict=True):
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    batch = numpy_batch(params)
    per_variant = [python_control_variant(*row) for row in slow]
    # ctrlrun's y is at t_k⁺, the peers record x before the update: the same samples.
    for name, got, tolerance in (("y", 0, 1e-9), ("overshoot", 1, 1e-9), ("PM", 2, 1e-6),
                                 ("GM", 3, 1e-6)):
        np.testing.assert_allclose(ours[got], batch[got], rtol=tolerance, atol=tolerance,
                                   err_msg=f"(b) {name}")
        reference = np.array([row[got] for row in per_variant])
        np.testing.assert_allclose(ours[got][: args.slow], reference, rtol=tolerance,
                                   atol=tolerance, err_msg=f"(a) {name}")
    print(f"{args.variants} variants: answers agree (y, overshoot to 1e-9; PM, GM to 1e-6)")

    def rate(function, count: int) -> float:
        start = time.perf_counter()
        function()
        return count / (time.perf_counter() - start)

    run_ours = lambda: ctrlrun_batch(experiments)  # noqa: E731
    run_compiled = lambda: ctrlrun_batch(compiled)  # noqa: E731
    run_batch = lambda: numpy_batch(params)  # noqa: E731
    run_rollout = lambda: numpy_batch(params, with_margins=False)  # noqa: E731
    run_slow = lambda: [python_control_variant(*row) for row in slow]  # noqa: E731
    rates = {"ctrlrun, NumPy batch axis (vm)": rate(run_ours, args.variants),
             "ctrlrun, compiled C loop (c)": rate(run_compiled, args.variants),
             "(a) python-control per variant": rate(run_slow, args.slow),
             "(b) hand-vectorised NumPy batch": rate(run_batch, args.variants),
             "(b') the same without margins": rate(run_rollout, args.variants)}
    for name, value in rates.items():
        print(f"  {name:34s} {value:10.0f} variants/s")
    # Paired rounds: one call of each side back to back, as ratios of variants per second.
    scale_a = args.variants / args.slow
    for name, ours_now in (("vm", run_ours), ("c", run_compiled)):
        against_a = paired_ratios(ours_now, run_slow, args.rounds, fast_repeats=1)
        against_b = paired_ratios(ours_now, run_batch, args.rounds, fast_repeats=1)
        against_rollout = paired_ratios(ours_now, run_rollout, args.rounds, fast_repeats=1)
        print(f"  ctrlrun ({name}) / (a), paired rounds: "
              + ", ".join(f"{r * scale_a:.2f}×" for r in against_a))
        print(f"  ctrlrun ({name}) / (b), paired rounds: "
              + ", ".join(f"{r:.2f}×" for r in against_b))
        print(f"  ctrlrun ({name}) / (b'), paired rounds: "
              + ", ".join(f"{r:.2f}×" for r in against_rollout))
    print("  target: ≥ 5000 variants/s where (b) gives about 7900/s, i.e. ≥ 0.63× (b); "
          f"{platform.machine()}, {platform.python_version()}, "
          f"ctrlrun {ctrlrun.__version__}, numpy {np.__version__}, scipy {scipy.__version__}, "
          f"control {control.__version__}; {date.today()}")
    # Variants the fast path cannot take (a nonlinear plant): the process pool's scaling.
    pool = pool_scaling(args.pool_variants)
    print(f"{args.pool_variants:.0f} variants of the nonlinear pendulum under PID: serial "
          f"{pool['serial_s']:.2f} s, process pool of 2 {pool['pool_s']:.2f} s "
          f"({pool['pool_ratio']:.2f}×, target ≥ 1.7×), Dask LocalCluster of 2 "
          f"{pool['dask_local_s']:.2f} s with its start ({pool['dask_ratio']:.2f}×); this "
          f"machine's ceiling (a busy loop, serial / pool of 2): {cpu_ceiling():.2f}×")


if __name__ == "__main__":
    main()
