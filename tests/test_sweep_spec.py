"""The ``sweep:`` language: grid values, Monte Carlo draws, located errors, the size bound.

References: itertools.product / zip and numpy.linspace for grids; numpy's
default_rng(SeedSequence([seed, i])) drawn here independently for Monte Carlo values;
the file's own line:column for errors.
"""

import itertools
import textwrap

import numpy as np
import pytest

from ctrlrun.errors import SpecError
from ctrlrun.spec import loads
from ctrlrun.sweep import plan_variants, sweep_values

BASE = textwrap.dedent("""\
    version: 1
    name: msd-sweep
    plant: {kind: library, model: mass_spring_damper, params: {m: 1.0, b: 0.5, k: 2.0}}
    controller: {kind: pid, kp: 15, ki: 8, kd: 3, sample_time: 0.01}
    simulation: {duration: 2.0, dt: 0.01}
    report: {figures: []}
    checks:
      - {metric: closed_loop_stable}
    """)


def _load(sweep: str):
    return loads(BASE + "sweep:\n" + textwrap.indent(textwrap.dedent(sweep), "  "), name="s.yaml")


def test_sweep_product_takes_every_combination_first_path_slowest():
    experiment = _load("""\
        parameters:
          controller.kp: [5, 10, 15]
          plant.params.m: {linspace: [0.8, 1.2, 5]}
        """)
    expected = list(itertools.product([5, 10, 15], np.linspace(0.8, 1.2, 5).tolist()))
    assert sweep_values(experiment) == expected
    assert experiment.sweep.count == 15


def test_sweep_zip_pairs_the_ith_values():
    experiment = _load("""\
        mode: zip
        parameters:
          controller.kp: [5, 10, 15]
          controller.ki: {linspace: [1, 3, 3]}
        """)
    assert sweep_values(experiment) == [(5, 1.0), (10, 2.0), (15, 3.0)]


def test_sweep_variant_applies_values_and_drops_the_sweep():
    experiment = _load("parameters: {controller.kp: [5, 10], plant.params.m: [2.5]}\n")
    variants = plan_variants(experiment)
    assert [v.experiment.controller.kp for v in variants] == [5.0, 10.0]
    assert all(v.experiment.plant.params.m == 2.5 and v.experiment.sweep is None
               for v in variants)
    assert variants[0].sha256 != variants[1].sha256


def test_sweep_monte_carlo_draws_follow_seed_sequence_of_seed_and_index():
    experiment = _load("""\
        samples: 7
        seed: 42
        parameters:
          plant.params.m: {relative: 0.2}
          plant.params.b: {uniform: [0.4, 0.6]}
          plant.params.k: {normal: [2, 0.1]}
        """)
    expected = []
    for i in range(7):
        rng = np.random.default_rng(np.random.SeedSequence([42, i]))
        expected.append((rng.uniform(0.8, 1.2), rng.uniform(0.4, 0.6), rng.normal(2, 0.1)))
    # The same generator calls give the same floats: compared exactly.
    assert sweep_values(experiment) == expected


def test_sweep_grid_with_distribution_gives_samples_per_grid_point():
    experiment = _load("""\
        samples: 3
        parameters:
          controller.kp: [5, 10]
          plant.params.m: {uniform: [0.9, 1.1]}
        """)
    values = sweep_values(experiment)
    assert [v[0] for v in values] == [5, 5, 5, 10, 10, 10]
    for i, (_, m) in enumerate(values):
        rng = np.random.default_rng(np.random.SeedSequence([0, i]))
        assert m == rng.uniform(0.9, 1.1)


def test_sweep_noise_seed_of_a_variant_is_derived_from_seed_and_index():
    text = BASE.replace("checks:", "noise:\n  - {kind: gaussian, std: 0.01, seed: 3}\nchecks:")
    experiment = loads(text + "sweep: {seed: 5, parameters: {controller.kp: [5, 5]}}\n")
    seeds = [v.experiment.noise[0].seed for v in plan_variants(experiment)]
    expected = [int(np.random.SeedSequence([5, i], spawn_key=(0, 3)).generate_state(1)[0])
                for i in range(2)]
    assert seeds == expected and seeds[0] != seeds[1]


@pytest.mark.parametrize(("sweep", "where", "message"), [
    ("parameters:\n  controller.kpp: [1]\n", "s.yaml:11:5: sweep.parameters.controller.kpp",
     "controller has no 'kpp' (did you mean 'kp'?)"),
    ("samples: 2\nparameters:\n  plant.params.x: {relative: 0.1}\n",
     "s.yaml:12:5: sweep.parameters.plant.params.x", "plant.params has no 'x'"),
    ("parameters:\n  controller.kind: [1]\n", "s.yaml:11:5: sweep.parameters.controller.kind",
     "expected a path to a number"),
    ("samples: 2\nparameters:\n  controller.td: {relative: 0.1}\n",
     "s.yaml:12:5: sweep.parameters.controller.td", "expected a nominal value"),
    ("mode: zip\nparameters:\n  controller.kp: [1, 2]\n  controller.ki: [1]\n",
     "s.yaml:10:3: sweep.mode", "expected grids of one length with mode: zip"),
    ("parameters:\n  plant.params.m: {uniform: [1, 2]}\n", "s.yaml:9:1: sweep.samples",
     "expected samples: N"),
    ("samples: 2000000\nparameters:\n  plant.params.m: {relative: 0.1}\n",
     "s.yaml:10:3: sweep.samples", "expected at most 1000000 variants, got 2000000"),
])
def test_sweep_errors_are_located_in_the_file(sweep, where, message):
    with pytest.raises(SpecError) as caught:
        loads(BASE + "sweep:\n" + textwrap.indent(sweep, "  "), name="s.yaml")
    text = str(caught.value)
    assert text.startswith(where), text
    assert message in text
