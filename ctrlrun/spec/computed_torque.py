"""``kind: computed_torque``: inverse-dynamics control of the two-link arm.

τ = M̂(q)·v + Ĉ(q, q̇)·q̇ + ĝ(q), v = q̈_d + Kd·(q̇_d − q̇) + Kp·(q_d − q) (Spong,
Hutchinson & Vidyasagar, *Robot Modeling and Control*, 2006, §8.3). The hatted terms are
the arm's own M, C, g evaluated with the plant's parameters, each replaced by the one
``model_params`` gives (a payload the controller does not know of, say). The state is
measured; q_d, q̇_d, q̈_d come from the reference (``kind: trajectory`` gives all three).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, create_model
from pydantic.fields import FieldInfo

from ctrlrun.spec.base import Positive, StrictModel, field_error
from ctrlrun.spec.plants import TwoLinkArm, TwoLinkArmParams

__all__ = ["ArmModelParams", "ComputedTorque", "check_computed_torque"]

_JOINTS = 2
_Gains = Annotated[list[Positive], Field(min_length=_JOINTS, max_length=_JOINTS,
                                         description="one gain per joint [joint 1, joint 2]")]



def _optional(info: FieldInfo) -> object:
    """A field's type with its constraints (Positive…), or None."""
    kept = Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation
    return kept | None


#: The arm's parameters, every one optional: those given replace the plant's in the model.
ArmModelParams = create_model(
    "ArmModelParams", __base__=StrictModel,
    **{name: (_optional(info), Field(None, description=info.description))
       for name, info in TwoLinkArmParams.model_fields.items()},
)


class ComputedTorque(StrictModel):
    """Computed torque on ``two_link_arm``: ``kp`` (1/s²) and ``kd`` (1/s) per joint; the
    error dynamics are ë + Kd·ė + Kp·e = 0 when the model is exact."""

    kind: Literal["computed_torque"]
    kp: _Gains
    kd: _Gains
    model_params: ArmModelParams = ArmModelParams()  # type: ignore[valid-type]
    sample_time: Positive | None = None


def check_computed_torque(plant: object) -> None:
    """Computed torque inverts the two-link arm's model: the plant must be that arm."""
    if not isinstance(plant, TwoLinkArm):
        got = getattr(plant, "model", getattr(plant, "kind", "?"))
        raise field_error("controller.kind", f"expected plant {{kind: library, model: "
                          f"two_link_arm}} for computed_torque (it inverts that arm's M, C, g), "
                          f"got {got}")
