"""Numeric plant models built from the language's plant specs."""

from ctrlrun.plants.library import library_plant
from ctrlrun.plants.linear import LinearPlant, linear_plant
from ctrlrun.plants.nonlinear_model import NonlinearModel
from ctrlrun.spec import plants as spec
from ctrlrun.spec.controllers import Linearize

__all__ = ["LinearPlant", "NonlinearModel", "build_nonlinear_model", "build_plant"]

# The library's linear plant specs, as one tuple (a union built per call costs ~1.5 us).
_LIBRARY = (spec.FirstOrder, spec.SecondOrder, spec.Fopdt, spec.MassSpringDamper, spec.DcMotor,
            spec.Oven)


def build_nonlinear_model(plant: spec.Plant) -> NonlinearModel | None:
    """The NonlinearModel of a nonlinear plant spec; None for a linear one."""
    if isinstance(plant, spec.NonlinearPlant):
        from ctrlrun.plants.nonlinear import nonlinear_model

        return nonlinear_model(plant)
    if isinstance(plant, spec.NonlinearLibraryPlant):
        from ctrlrun.plants.nonlinear_library import library_model

        return library_model(plant)
    return None


def build_plant(plant: spec.Plant, at: Linearize | None = None) -> LinearPlant:
    """The LinearPlant of a plant spec; of a nonlinear one, its linearisation (in
    deviations; see build_nonlinear_model for the plant itself) at the controller's
    ``linearize:`` point ``at``, else at the equilibrium. ``at`` is for nonlinear plants
    only (the spec refuses it on a linear one)."""
    model = build_nonlinear_model(plant)
    if model is not None:
        from ctrlrun.plants.nonlinear import design_point, linearize

        return linearize(model, *design_point(model, at))
    if isinstance(plant, _LIBRARY):
        return library_plant(plant)
    return linear_plant(plant)
