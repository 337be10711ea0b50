"""The seed's sliding-mode case for bench_advanced.py: ctrlrun's experiment and the seed's
own loop.

``EXPERIMENT`` is run by ``ctrlrun.run``; ``seed_loop()`` is the seed tutorial's loop
(/work/shared/seed/000_e4b023d348ed9298.txt, "Sliding Mode Control for a nonlinear
system"), copied as written, Python scalars and one semi-implicit Euler step per 1 ms
sample, plotting left out, over the experiment's duration.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ctrlrun.spec import load

__all__ = ["EXPERIMENT", "NOTE", "seed_loop"]

EXPERIMENT = Path(__file__).resolve().parents[1] / "experiments" / "smc_seed_sat.yaml"
NOTE = ("Sliding mode, the seed's case (x'' = -x³ + u + 1.5·sin 3t, x_d = 2, λ = 5, η = 2, "
        "φ = 0.1, sat, 1 kHz) over the experiment's 10 s (the seed runs 5 s). The seed "
        "steps x' then x by Euler once per sample; ctrlrun integrates the nonlinear plant "
        "by RK4 every 1 ms with u held, so they agree to O(h). The seed records x after "
        "its update (its 't' is t + dt) and s, u before. ctrlrun's run also analyses and "
        "checks (the report is not timed).")


def seed_loop() -> dict[str, np.ndarray]:
    """The seed's sliding-mode loop, as written, on the experiment's time grid."""
    duration = load(EXPERIMENT).simulation.duration

    dt = 0.001
    t = np.arange(0, duration, dt)
    x_desired = 2.0  # desired position

    # SMC parameters
    lam = 5.0      # sliding surface slope
    eta = 2.0      # switching gain (must exceed max disturbance)
    phi = 0.1      # boundary layer thickness (for chattering reduction)

    x, x_dot = 0.0, 0.0  # initial conditions
    positions, surfaces, controls = [], [], []

    for i in range(len(t)):
        # Tracking error and sliding surface
        e = x - x_desired
        s = x_dot + lam * e  # s = e_dot + lambda * e

        # External disturbance (unknown to controller)
        d = 1.5 * np.sin(3 * t[i])

        # SMC control law with saturation (reduces chattering)
        # u_eq = x^3 - lambda * x_dot (equivalent control)
        # u_sw = -eta * sat(s/phi) (switching control)
        u_eq = x**3 - lam * x_dot
        u_sw = -eta * np.clip(s / phi, -1, 1)  # saturation function
        u = u_eq + u_sw

        # Plant dynamics: x_ddot = -x^3 + u + d
        x_ddot = -x**3 + u + d
        x_dot += x_ddot * dt
        x += x_dot * dt

        positions.append(x)
        surfaces.append(s)
        controls.append(u)

    return {"t": t + dt, "y": np.array(positions), "s": np.array(surfaces),
            "u": np.array(controls)}
