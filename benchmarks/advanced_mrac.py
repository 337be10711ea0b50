"""The seed's MRAC case for bench_advanced.py: ctrlrun's experiment and the seed's own loop.

``EXPERIMENT`` is run by ``ctrlrun.run``; ``seed_loop()`` is the seed tutorial's loop
(/work/shared/seed/000_e4b023d348ed9298.txt, "Simple MRAC"), copied as written, Python
scalars and one Euler step per 1 ms sample, plotting left out, over the experiment's
duration.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ctrlrun.spec import load

__all__ = ["EXPERIMENT", "NOTE", "seed_loop"]

EXPERIMENT = Path(__file__).resolve().parents[1] / "experiments" / "mrac_seed_lyapunov.yaml"
NOTE = ("MRAC, the seed's case (a = -2, b = 3, a_m = -5, b_m = 5, γ = 10, square-wave r, "
        "1 kHz) over the experiment's 40 s (the seed runs 10 s). The seed's loop is the "
        "Lyapunov rule (it calls it the MIT rule) with a forward-Euler plant and model; "
        "ctrlrun samples the plant and the model exactly (ZOH) and adapts by forward Euler, "
        "so the two agree to O(h) (a few 1e-3 in y, θ̂, k̂). The seed records after its "
        "update: its values are at t + dt, and its 't' says so. ctrlrun's run also analyses "
        "and checks (the report is not timed).")


def seed_loop() -> dict[str, np.ndarray]:
    """The seed's MRAC loop, as written, on the experiment's time grid."""
    duration = load(EXPERIMENT).simulation.duration

    a_true = -2.0    # true (unknown) plant parameter
    b_true = 3.0     # true (unknown) input gain

    a_m = -5.0       # desired model dynamics
    b_m = 5.0        # desired model input gain

    # Adaptation gains (learning rates)
    gamma_theta = 10.0
    gamma_k = 10.0

    dt = 0.001
    t = np.arange(0, duration, dt)
    r = np.sign(np.sin(0.5 * t))  # square wave reference

    y = 0.0           # plant output
    y_m = 0.0         # model output
    theta_hat = 0.0   # estimated feedforward gain
    k_hat = 0.0       # estimated feedback gain

    outputs, model_outputs, errors = [], [], []
    controls, thetas, ks = [], [], []

    for i in range(len(t)):
        # Tracking error
        e = y - y_m

        # Adaptive control law
        u = theta_hat * r[i] + k_hat * y

        # Plant dynamics (unknown to controller)
        y_dot = a_true * y + b_true * u
        y = y + y_dot * dt

        # Reference model dynamics
        y_m_dot = a_m * y_m + b_m * r[i]
        y_m = y_m + y_m_dot * dt

        # Adaptation laws (MIT rule)
        theta_hat -= gamma_theta * e * r[i] * dt
        k_hat -= gamma_k * e * y * dt

        outputs.append(y)
        model_outputs.append(y_m)
        errors.append(e)
        controls.append(u)
        thetas.append(theta_hat)
        ks.append(k_hat)

    return {"t": t + dt, "y": np.array(outputs), "y_m": np.array(model_outputs),
            "e": np.array(errors), "u": np.array(controls), "theta_hat": np.array(thetas),
            "k_hat": np.array(ks)}
