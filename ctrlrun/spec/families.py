"""The controller union of the language: every family's spec model, told apart by ``kind``.

Each family beyond PID, state feedback and MPC has its own spec module (several build on
the models of ``spec/controllers.py``); a new family adds one import and one member here.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from ctrlrun.spec.cascade import Cascade
from ctrlrun.spec.computed_torque import ComputedTorque
from ctrlrun.spec.controllers import Lqr, Mpc, Nmpc, OpenLoop, Pid, StateFeedback
from ctrlrun.spec.gain_schedule import GainSchedule
from ctrlrun.spec.hinf import Hinf
from ctrlrun.spec.mrac import Mrac
from ctrlrun.spec.sliding_mode import SlidingMode

__all__ = ["Controller"]

Controller = Annotated[Pid | OpenLoop | Lqr | StateFeedback | Mpc | Nmpc | Cascade | GainSchedule
                       | Mrac | SlidingMode | ComputedTorque | Hinf,
                       Field(discriminator="kind")]
