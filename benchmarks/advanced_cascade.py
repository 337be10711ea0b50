"""Cascaded multi-rate PID on the KUKA joint: the case bench_advanced.py times against a seed loop.

EXPERIMENT is ctrlrun's run (experiments/kuka_joint_cascade.yaml: 3-state DC motor, 1 rad
position step, 0.2 N·m load-torque step at 0.5 s; position PD at 250 Hz, velocity PI at
500 Hz, current PI at 1 kHz; 1 s). The seed tutorial describes this cascade (its KUKA LBR
iiwa case study) but has no loop for it, so ``seed_loop`` is NOT the seed's code: it is a
plain NumPy loop in the seed's style (one Python iteration per 1 ms step, a PID class per
loop with clamping anti-windup, each outer loop computed when ``step % every == 0`` and
held otherwise, the motor integrated by explicit Euler at dt = 1 ms), written for the same
case with the experiment's laws (derivative on the measurement through its first-order
filter, the experiment's limits). See NOTE for how its answer compares.

Run alone (checks the loop against ctrlrun and prints the difference):
.venv/bin/python benchmarks/advanced_cascade.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["EXPERIMENT", "NOTE", "OUTPUT", "seed_loop"]

EXPERIMENT = Path(__file__).resolve().parents[1] / "experiments" / "kuka_joint_cascade.yaml"
OUTPUT = "angle"  # the first output in seed_loop()'s record
NOTE = ("cascade: the seed has no loop for it; the peer is a plain NumPy loop in the seed's "
        "style written for this case (labelled so), not the seed's code. It integrates the "
        "motor by explicit Euler at 1 ms (h·R/L = 0.5 on the electrical pole) where ctrlrun "
        "takes an RK4 step, so the angle differs by up to 1.5e-2 rad on the 1 rad step; "
        "with an RK4 step in its place the loops' outputs agree with ctrlrun's to 1e-14 "
        "until the load step at 0.5 s (2.5e-5 rad after it, where the load's sign(t − "
        "t_load) switches inside a step)")

# The experiment's numbers (experiments/kuka_joint_cascade.yaml), restated for the loop.
_DT, _DURATION = 0.001, 1.0
_J, _B, _KT, _KE, _R, _L = 0.01, 0.001, 0.1, 0.1, 1.0, 0.002
_T_LOAD, _T_AT = 0.2, 0.5
_STEP = 1.0


class _SeedPid:
    """The seed's PIDController, with the experiment's derivative (on the measurement,
    filtered by Tf) and clamping: the integral is kept only when the output is not
    saturated or the error unwinds it."""

    def __init__(self, kp: float, ki: float, kd: float, dt: float, tf: float,
                 limits: tuple[float, float]) -> None:
        self.kp, self.ki, self.kd, self.dt, self.tf = kp, ki, kd, dt, tf
        self.limits = limits
        self.integral = 0.0
        self.derivative = 0.0
        self.prev_measurement: float | None = None

    def compute(self, setpoint: float, measurement: float) -> float:
        error = setpoint - measurement
        if self.prev_measurement is None:
            self.prev_measurement = measurement
        self.derivative = (self.tf * self.derivative
                           - self.kd * (measurement - self.prev_measurement)) / (self.tf + self.dt)
        output = self.kp * error + self.integral + self.derivative
        clipped = float(np.clip(output, *self.limits))
        increment = self.ki * self.dt * error
        if (output > self.limits[1] and increment > 0) or (output < self.limits[0]
                                                            and increment < 0):
            increment = 0.0
        self.integral += increment
        self.prev_measurement = measurement
        return clipped


def seed_loop() -> dict[str, np.ndarray]:
    """The case as a seed-style Euler loop: t, r, angle, speed, current, u (volts) and each
    loop's output (position_u, velocity_u) on the 1 ms grid (u held over each step)."""
    t = np.arange(round(_DURATION / _DT) + 1) * _DT
    position = _SeedPid(20.0, 0.0, 0.2, 0.004, 0.004, (-10.0, 10.0))
    velocity = _SeedPid(10.0, 200.0, 0.0, 0.002, 0.0, (-5.0, 5.0))
    current = _SeedPid(1.2, 600.0, 0.0, 0.001, 0.0, (-24.0, 24.0))
    angle = speed = amps = 0.0
    speed_ref = current_ref = 0.0
    out = {name: np.zeros(t.size) for name in ("angle", "speed", "current", "u",
                                               "position_u", "velocity_u")}
    for i in range(t.size):
        if i % 4 == 0:
            speed_ref = position.compute(_STEP, angle)
        if i % 2 == 0:
            current_ref = velocity.compute(speed_ref, speed)
        voltage = current.compute(current_ref, amps)
        for name, value in (("angle", angle), ("speed", speed), ("current", amps),
                            ("u", voltage), ("position_u", speed_ref),
                            ("velocity_u", current_ref)):
            out[name][i] = value
        load = _T_LOAD * (1 + np.sign(t[i] - _T_AT)) / 2
        d_angle = speed
        d_speed = (_KT * amps - _B * speed - load) / _J
        d_amps = (voltage - _R * amps - _KE * speed) / _L
        angle, speed, amps = angle + _DT * d_angle, speed + _DT * d_speed, amps + _DT * d_amps
    return {"t": t, "r": np.full(t.size, _STEP), **out}


if __name__ == "__main__":
    import ctrlrun

    ours = ctrlrun.run(ctrlrun.load(EXPERIMENT)).timeseries
    theirs = seed_loop()
    gap = np.max(np.abs(ours["angle"] - theirs["angle"]))
    print(f"largest |angle difference| (ctrlrun RK4 vs seed-style Euler): {gap:.3g} rad")
    print(NOTE)
