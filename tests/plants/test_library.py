"""library_plant: the description rows of the plant table and the SISO output row.

Reference: the spec's own params, as written (unset optional ones left out, defaults
shown), formatted with ``:g``; the mass-spring-damper's state space written by hand.
"""

import numpy as np

from ctrlrun.plants.library import library_plant
from ctrlrun.spec.plants import DcMotor, MassSpringDamper


def test_description_rows_are_the_set_params():
    motor = DcMotor(kind="library", model="dc_motor",
                    params={"J": 0.01, "b": 0.1, "Kt": 0.01, "Ke": 0.01, "R": 1})
    assert library_plant(motor).description == (
        ("model", "dc_motor"), ("J", "0.01"), ("b", "0.1"), ("Kt", "0.01"), ("Ke", "0.01"),
        ("R", "1"), ("output", "speed"))
    with_inductance = DcMotor(kind="library", model="dc_motor", params={
        "J": 0.01, "b": 0.1, "Kt": 0.01, "Ke": 0.01, "R": 1, "L": 0.5, "output": "angle"})
    assert library_plant(with_inductance).description[-2:] == (("L", "0.5"),
                                                               ("output", "angle"))


def test_mass_spring_damper_model():
    plant = library_plant(MassSpringDamper(kind="library", model="mass_spring_damper",
                                           params={"m": 2.0, "b": 0.5, "k": 3.0}))
    np.testing.assert_array_equal(plant.A, [[0.0, 1.0], [-1.5, -0.25]])
    np.testing.assert_array_equal(plant.B, [[0.0], [0.5]])
    assert plant.C.tolist() == [[1.0, 0.0]] and plant.C.dtype == float
    assert plant.description == (("model", "mass_spring_damper"), ("m", "2"), ("b", "0.5"),
                                 ("k", "3"))
