"""The compiled rollout is keyed on the loop's structure: plant variants trace once.

Reference for the numbers: the Python loop (``backend="python"``), which evaluates the
same period with NumPy and never traces; the traced rollout of each variant must equal
it to 1e-12. The trace count is ``_period_function``'s LRU statistics.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ctrlrun.compile import compile_experiment, simulate_pipeline
from ctrlrun.sim import engine, native
from tests.conftest import make_experiment

PID = {"kind": "pid", "kp": 15, "ki": 8, "kd": 3, "output_limits": [-20, 20],
       "anti_windup": "clamping", "sample_time": 0.002,
       "derivative": {"on": "measurement", "filter_time_constant": 0.01}}


def msd(m: float, b: float, k: float, backend: str = "vm"):
    """The seed mass-spring-damper under a saturating PID, 1 s at 1 kHz."""
    return make_experiment(
        plant={"kind": "library", "model": "mass_spring_damper",
               "params": {"m": m, "b": b, "k": k}},
        controller=PID, reference=[{"kind": "step", "amplitude": 1.0, "at": 0.0}],
        disturbances=[{"kind": "step", "amplitude": 5.0, "at": 0.5, "enters": "input"}],
        simulation={"duration": 1.0, "dt": 0.001, "backend": backend})


def delayed(gain: float, pole: float):
    """A first-order lag with a fractional dead time (Γ1 set) under a PI."""
    return make_experiment(
        plant={"kind": "transfer_function", "num": [gain], "den": [1.0, pole],
               "delay": 0.0125},
        controller={"kind": "pid", "kp": 0.8, "ki": 2.0, "sample_time": 0.01},
        simulation={"duration": 1.0, "dt": 0.01})


def _close(a, b) -> None:
    """Traced against the Python loop: the same arithmetic, reordered at most."""
    for name in ("y", "u", "x", "y_before_sample"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("build", [
    lambda i: msd(1.0 + 0.05 * i, 0.5 - 0.03 * i, 2.0 + 0.2 * i),
    lambda i: delayed(1.0 + 0.3 * i, 1.0 + 0.5 * i),
], ids=["mass_spring_damper", "fractional_delay"])
def test_plant_variants_trace_once(build) -> None:
    engine._period_function.cache_clear()
    engine._vm_block.cache_clear()
    pipelines = [compile_experiment(build(i)) for i in range(6)]
    for pipeline in pipelines:
        traced = simulate_pipeline(pipeline, backend="compiled")
        _close(traced, simulate_pipeline(pipeline, backend="python"))
    assert engine._period_function.cache_info().misses == 1
    assert engine._vm_block.cache_info().misses == 1


def test_plant_structure_key_ignores_values_not_pattern() -> None:
    """Two plants alike but for values share a key; a new zero entry changes it."""
    a, b = (compile_experiment(msd(m, 0.5, 2.0)) for m in (1.0, 1.3))
    key_a = engine.rollout_structure(a.sampled_plant, a.controller)[1]
    key_b = engine.rollout_structure(b.sampled_plant, b.controller)[1]
    assert key_a == key_b and hash(key_a) == hash(key_b)
    Phi = a.sampled_plant.Phi.copy()
    Phi[0, 1] = 0.0
    sparser = dataclasses.replace(a.sampled_plant, Phi=Phi)
    assert engine.rollout_structure(sparser, a.controller)[1] != key_a


@pytest.mark.skipif(native.find_compiler()[0] is None, reason="no C compiler here")
def test_plant_variants_same_numbers_in_c(tmp_path, monkeypatch) -> None:
    """One compiled library serves every plant variant; C equals the virtual machine."""
    monkeypatch.setenv(native.CACHE_ENV, str(tmp_path))
    engine._c_scan.cache_clear()
    try:
        for m in (0.8, 1.0, 1.2):
            c = simulate_pipeline(compile_experiment(msd(m, 0.45, 2.1, "c")))
            vm = simulate_pipeline(compile_experiment(msd(m, 0.45, 2.1, "vm")))
            assert c.backend == "c"
            _close(c, vm)
        assert engine._c_scan.cache_info().misses == 1
        assert len(list((tmp_path / "c").glob("*.so"))) == 1
    finally:
        engine._c_scan.cache_clear()
