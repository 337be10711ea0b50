"""compile: an experiment's plant, controller and signals as numeric objects.

The stage every consumer shares — the pipeline's run, tuning's evaluations, the
analysis of an experiment, the benchmarks.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal, NamedTuple

import numpy as np
from pydantic import BaseModel
from pydantic_core import to_json

from ctrlrun.controllers import Controller, OpenLoopController, build_controller
from ctrlrun.errors import CtrlrunError
from ctrlrun.plants import LinearPlant, NonlinearModel, build_nonlinear_model, build_plant
from ctrlrun.plants.discretize import DiscretePlant, discretize, discretize_many
from ctrlrun.plants.nonlinear import (
    CompiledModel,
    SampledNonlinearPlant,
    compile_model,
)
from ctrlrun.sim.engine import Progress, Trajectory, simulate
from ctrlrun.sim.signals import (
    SampledSignals,
    reference_preview,
    sample_noise,
    sample_signals,
)
from ctrlrun.spec import Experiment
from ctrlrun.spec.controllers import OpenLoop, Pid
from ctrlrun.spec.signals import GaussianNoise
from ctrlrun.spec.sliding_mode import SlidingMode

__all__ = ["Pipeline", "compile_experiment", "compile_experiments", "simulate_pipeline"]


@dataclass(frozen=True)
class Pipeline:
    """The numeric objects an experiment compiles to.

    For a nonlinear plant, ``plant`` is its linearisation (a LinearPlant in deviations,
    with its ``operating_point``: the controller's ``linearize:`` point or the
    equilibrium), which analysis and designs use; ``sampled_plant`` is
    the nonlinear plant the simulation steps, from the absolute initial state, and
    ``nonlinear`` its compiled model (None for a linear plant).
    """

    experiment: Experiment
    plant: LinearPlant
    sampled_plant: DiscretePlant | SampledNonlinearPlant
    controller: Controller
    signals: SampledSignals
    nonlinear: CompiledModel | None = None

    @property
    def x0(self) -> np.ndarray:
        """The initial state the simulation starts from (absolute for a nonlinear plant)."""
        if self.nonlinear is not None:
            return np.array(self.nonlinear.model.x0, dtype=float)
        return self.plant.x0

    @property
    def open_loop(self) -> bool:
        """True for ``kind: open_loop``: u = r, no feedback."""
        return isinstance(self.controller, OpenLoopController)


def compile_experiment(experiment: Experiment) -> Pipeline:
    """Build plant, controller and signals of a validated experiment."""
    model, plant = _plants(experiment)
    signals = _signals(experiment, plant, experiment.noise)
    controller = _controller(experiment, plant, model, signals)
    sampled = discretize(plant, experiment.simulation.dt) if model is None else None
    return _pipeline(experiment, model, plant, controller, signals, sampled)


def _plants(experiment: Experiment) -> tuple[NonlinearModel | None, LinearPlant]:
    """The nonlinear model (None for a linear plant) and the LinearPlant of the spec."""
    model = build_nonlinear_model(experiment.plant)
    # A state-feedback design's linearize: point, where the plant is linearised for the
    # design and the analysis (its equilibrium otherwise). Looked up among the fields: a
    # missing attribute of a pydantic model costs ~30 us.
    controller = experiment.controller
    at = controller.linearize if "linearize" in type(controller).model_fields else None
    plant = build_plant(experiment.plant, at)
    return model, plant


def _signals(experiment: Experiment, plant: LinearPlant,
             noise: Sequence[GaussianNoise]) -> SampledSignals:
    """Reference, disturbances and ``noise`` on the simulation grid of ``experiment``."""
    sim = experiment.simulation
    n_steps = round(sim.duration / sim.dt)
    t = np.arange(n_steps + 1) * sim.dt
    open_loop = isinstance(experiment.controller, OpenLoop)
    return sample_signals(
        experiment.reference, experiment.disturbances, noise, t,
        experiment.sample_time, n_inputs=plant.n_inputs, n_outputs=plant.n_outputs,
        reference_channels=plant.n_inputs if open_loop else plant.n_outputs,
    )


def _controller(experiment: Experiment, plant: LinearPlant, model: NonlinearModel | None,
                signals: SampledSignals) -> Controller:
    """The numeric controller of ``experiment`` for ``plant`` (designed on it where the
    family designs)."""
    sim = experiment.simulation
    substeps = max(1, round(experiment.sample_time / sim.dt))
    return build_controller(
        experiment.controller, experiment.sample_time, plant,
        reference=signals.r[:, ::substeps], model=model,
        preview=reference_preview(experiment.reference, plant.n_outputs),
        model_steps=substeps * sim.substeps)


def _pipeline(experiment: Experiment, model: NonlinearModel | None, plant: LinearPlant,
              controller: Controller, signals: SampledSignals,
              sampled: DiscretePlant | None) -> Pipeline:
    """The Pipeline of the built parts; ``sampled`` is the ZOH of a linear ``plant``."""
    sim = experiment.simulation
    return Pipeline(
        experiment=experiment,
        plant=plant,
        # The simulation starts from Pipeline.x0: the sampled plant holds the dynamics only,
        # so runs from other initial states share its compiled rollout.
        sampled_plant=sampled if model is None else SampledNonlinearPlant(
            model.dynamics(), sim.dt, sim.integrator, sim.substeps, sim.rtol, sim.atol),
        controller=controller,
        signals=signals,
        nonlinear=None if model is None else compile_model(model),
    )


# Families whose build reads only their spec, the sample time and the plant's channel
# counts (see build_controller): one controller object serves every variant with equal
# inputs. The others design on the plant, preview the reference or predict with the model
# (and MPC keeps a per-run solve log): built per variant.
_PLANT_FREE_CONTROLLERS = (Pid, SlidingMode, OpenLoop)


def compile_experiments(experiments: Sequence[Experiment]) -> list[Pipeline | CtrlrunError]:
    """compile_experiment of each experiment, or the CtrlrunError it raises, in order.

    Built once for the variants that share it: the signals of each distinct signal spec
    (with the grid, sample time and channel counts), the controller of each distinct
    plant-free controller spec, the LinearPlant of each distinct linear plant spec.
    These are pure functions of the keyed inputs, so each entry equals compile_experiment's
    (arrays bitwise); shared signal arrays are made read-only.
    """
    shared = _Shared()
    parts: list[_Parts | CtrlrunError] = []
    for experiment in experiments:
        try:
            model, plant = shared.plants(experiment)
            signals = shared.signals(experiment, plant)
            controller = shared.controller(experiment, plant, model, signals)
            parts.append(_Parts(experiment, model, plant, controller, signals))
        except CtrlrunError as error:
            parts.append(error)
    sampled = _sampled([part for part in parts if isinstance(part, _Parts)])
    pipelines: list[Pipeline | CtrlrunError] = []
    for part in parts:
        if isinstance(part, CtrlrunError):
            pipelines.append(part)
            continue
        try:
            zoh = None
            if part.model is None:
                h = part.experiment.simulation.dt
                # None where discretize raises: it raises that variant's own error.
                zoh = sampled[id(part.plant), h] or discretize(part.plant, h)
            pipelines.append(_pipeline(*part, zoh))
        except CtrlrunError as error:
            pipelines.append(error)
    return pipelines


class _Parts(NamedTuple):
    """What a variant is built from before its plant is sampled (_pipeline's arguments)."""

    experiment: Experiment
    model: NonlinearModel | None
    plant: LinearPlant
    controller: Controller
    signals: SampledSignals


def _sampled(parts: Sequence[_Parts]) -> dict[tuple[int, float], DiscretePlant | None]:
    """The ZOH of each distinct linear plant object at its simulation step (s), batched
    (discretize_many: None where discretize raises)."""
    plants: dict[tuple[int, float], LinearPlant] = {}
    for part in parts:
        if part.model is None:
            plants.setdefault((id(part.plant), part.experiment.simulation.dt), part.plant)
    sampled = discretize_many(list(plants.values()), [h for _, h in plants])
    return dict(zip(plants, sampled, strict=True))


@dataclass
class _Shared:
    """What variants of one compile_experiments call share, by exact keys of its inputs.

    A spec sub-model is keyed by its class and its JSON (floats round-trip exactly, -0.0
    and non-finite values kept apart), once per object. Only successful builds are kept:
    a variant whose build raises raises again on its own.
    """

    keys: dict[int, tuple[BaseModel, type, bytes]] = field(default_factory=dict)
    linear_plants: dict[Hashable, LinearPlant] = field(default_factory=dict)
    sampled_signals: dict[Hashable, SampledSignals] = field(default_factory=dict)
    controllers: dict[Hashable, Controller] = field(default_factory=dict)

    def key(self, model: BaseModel | None) -> Hashable:
        """The exact content key of a (frozen) spec model, ``None`` for None."""
        if model is None:
            return None
        known = self.keys.get(id(model))
        if known is None:  # the entry holds the model: its id is not reused meanwhile
            known = self.keys[id(model)] = (
                model, type(model), to_json(model, inf_nan_mode="constants"))
        return known[1:]

    def plants(self, experiment: Experiment) -> tuple[NonlinearModel | None, LinearPlant]:
        """_plants of ``experiment``; a linear plant built once per distinct spec."""
        # build_plant reads the linearize: point of nonlinear plants only, not kept here.
        key = self.key(experiment.plant)
        plant = self.linear_plants.get(key)
        if plant is not None:
            return None, plant
        model, plant = _plants(experiment)
        if model is None:  # a nonlinear model is built per variant
            self.linear_plants[key] = plant
        return model, plant

    def signals(self, experiment: Experiment, plant: LinearPlant) -> SampledSignals:
        """_signals of ``experiment``, once per distinct input (the times are positive);
        the noise apart, as a sweep gives each variant its own seeds."""
        sim = experiment.simulation
        key = (round(sim.duration / sim.dt), sim.dt, experiment.sample_time, plant.n_inputs,
               plant.n_outputs, isinstance(experiment.controller, OpenLoop),
               *map(self.key, (*experiment.reference, None, *experiment.disturbances)))
        noisy_key = (*key, None, *map(self.key, experiment.noise)) if experiment.noise else key
        signals = self.sampled_signals.get(noisy_key)
        if signals is not None:
            return signals
        signals = self.sampled_signals.get(key)
        if signals is None:
            signals = self.sampled_signals[key] = _signals(experiment, plant, ())
        if experiment.noise:
            signals = self.sampled_signals[noisy_key] = replace(
                signals, noise=sample_noise(experiment.noise, plant.n_outputs, signals.t.size))
        for value in vars(signals).values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
        return signals

    def controller(self, experiment: Experiment, plant: LinearPlant,
                   model: NonlinearModel | None, signals: SampledSignals) -> Controller:
        """_controller of ``experiment``; of a plant-free family, once per distinct input."""
        if type(experiment.controller) not in _PLANT_FREE_CONTROLLERS:  # not a subclass
            return _controller(experiment, plant, model, signals)
        key = (self.key(experiment.controller), experiment.sample_time, plant.n_inputs,
               plant.n_outputs)
        controller = self.controllers.get(key)
        if controller is None:
            controller = self.controllers[key] = _controller(experiment, plant, model, signals)
        return controller


def simulate_pipeline(
    pipeline: Pipeline,
    *,
    backend: Literal["auto", "compiled", "python"] = "auto",
    progress: Progress | None = None,
) -> Trajectory:
    """Run the compiled experiment's closed loop (raises SimulationDivergedError).

    ``backend`` is the path (traced or Python loop); what evaluates the traced loop is the
    experiment's ``simulation.backend`` (``vm`` or ``c``).
    """
    return simulate(
        pipeline.sampled_plant, pipeline.x0, pipeline.controller, pipeline.signals,
        divergence_limit=pipeline.experiment.simulation.divergence_limit, backend=backend,
        evaluator=pipeline.experiment.simulation.backend, progress=progress,
    )
