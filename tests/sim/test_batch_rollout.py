"""The NumPy batch-axis rollout against the engine's own rollout of each loop alone.

Reference: ``simulate`` of each variant by itself (the virtual machine, and the Python
loop for a fractional dead time) — the same period evaluated one loop at a time; the
batch must give every recorded signal to 1e-12 and the same divergence.
"""

from __future__ import annotations

import numpy as np
import pytest

from ctrlrun.compile import compile_experiment, simulate_pipeline
from ctrlrun.errors import SimulationDivergedError
from ctrlrun.sim.batch_rollout import same_structure, simulate_batch
from ctrlrun.sim.engine import simulate
from tests.sim.test_structure_key import delayed, msd


def _batch(pipelines):
    return simulate_batch([p.sampled_plant for p in pipelines], [p.x0 for p in pipelines],
                          [p.controller for p in pipelines], [p.signals for p in pipelines],
                          divergence_limit=1e6)


@pytest.mark.parametrize("build", [
    lambda i: msd(1.0 + 0.1 * i, 0.5, 2.0 - 0.2 * i),  # two plant steps a period, ±20 limits
    lambda i: delayed(1.0 + 0.5 * i, 2.0 - 0.4 * i),  # Γ1 and the input register
], ids=["substeps", "fractional_delay"])
def test_batch_rollout_equals_each_loop_alone(build) -> None:
    pipelines = [compile_experiment(build(i)) for i in range(4)]
    assert same_structure([p.sampled_plant for p in pipelines],
                          [p.controller for p in pipelines])
    for batched, pipeline in zip(_batch(pipelines), pipelines, strict=True):
        alone = simulate_pipeline(pipeline)
        for name in ("y", "y_before_sample", "y_measured", "u", "x", "internals"):
            np.testing.assert_allclose(getattr(batched, name), getattr(alone, name),
                                       rtol=1e-12, atol=1e-12, err_msg=name)
        assert batched.backend == "numpy-batch"


def test_batch_rollout_divergence_as_alone() -> None:
    """A PI with a destabilising gain diverges alone and in the batch, with one message."""
    pipelines = [compile_experiment(delayed(1.0, 1.0)),
                 compile_experiment(delayed(400.0, 1.0))]
    batched = _batch(pipelines)
    loop = pipelines[1]
    with pytest.raises(SimulationDivergedError) as alone:
        simulate(loop.sampled_plant, loop.x0, loop.controller, loop.signals,
                 divergence_limit=1e6)
    assert isinstance(batched[1], SimulationDivergedError)
    assert str(batched[1]) == str(alone.value)
    np.testing.assert_allclose(batched[0].y, simulate_pipeline(pipelines[0]).y, rtol=1e-12)

