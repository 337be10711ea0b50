"""Model-reference adaptive control (MRAC) of a first-order plant: the spec."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from ctrlrun.spec.base import Coefficient, Finite, Positive, StrictModel

__all__ = ["MRAC_METRICS", "AdaptationGains", "InitialGains", "Mrac", "ReferenceModel"]

#: Metrics of an MRAC run: the model-following error e = y − y_m and the gains' errors.
MRAC_METRICS = ("model_error_max", "model_error_final", "parameter_error_final")


class ReferenceModel(StrictModel):
    """ẏ_m = a_m·y_m + b_m·r: the response the adapted loop should follow (a_m < 0, 1/s)."""

    a_m: Annotated[Finite, Field(lt=0)]
    b_m: Coefficient


class AdaptationGains(StrictModel):
    """Adaptation gains γ_θ (of the feed-forward gain θ̂) and γ_k (of the feedback gain k̂)."""

    theta: Positive
    k: Positive


class InitialGains(StrictModel):
    """θ̂ and k̂ at t = 0."""

    theta: Coefficient = 0.0
    k: Coefficient = 0.0


class Mrac(StrictModel):
    """MRAC: u = θ̂·r + k̂·y, the gains adapted so that y follows the reference model.

    ``rule: lyapunov``: θ̂' = −γ_θ·sgn(b)·e·r, k̂' = −γ_k·sgn(b)·e·y with e = y − y_m
    (V = e²/2 + |b|(θ̃²/γ_θ + k̃²/γ_k)/2 has V' = a_m·e² ≤ 0). ``rule: mit``: the MIT
    rule's gradient of e²/2, θ̂' = −γ_θ·sgn(b)·e·φ_r, k̂' = −γ_k·sgn(b)·e·φ_y, where the
    sensitivities φ are r and y through −a_m/(s − a_m) (unnormalised; no stability
    guarantee). ``b_sign`` is the sign of the plant's input gain b, the one thing the
    law must know of the plant.
    """

    kind: Literal["mrac"]
    rule: Literal["mit", "lyapunov"] = "lyapunov"
    reference_model: ReferenceModel
    gamma: AdaptationGains
    initial_gains: InitialGains = InitialGains()
    b_sign: Literal[1, -1] = 1
    sample_time: Positive | None = None
