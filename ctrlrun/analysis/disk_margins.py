"""Symmetric disk margins of a SISO loop: how far L stays from −1 under gain and phase
changes made together.

The loop tolerates every multiplicative change f of its gain inside the disk
D(α) = {(1 + δ·α/2)/(1 − δ·α/2) : |δ| ≤ 1} (skew σ = 0, gain changes up and down
weighted alike) for α below the disk margin α_max = 1/‖(S − T)/2‖∞, ‖(S − T)/2‖∞ =
sup over ω of |1 − L|/(2·|1 + L|). The disk meets the real axis at the gains
(2 − α)/(2 + α) and (2 + α)/(2 − α) (disk-based gain margin, dB) and the unit circle at
the phases ±2·atan(α/2) (disk-based phase margin). For a discrete loop ω runs over
[0, π/h] on z = e^(jωh). Of an unstable closed loop no disk margin is reported (the
callers drop it with the other margins).

References
----------
P. Seiler, A. Packard and P. Gahinet, "An Introduction to Disk Margins", IEEE Control
Systems Magazine 40(5), 2020: α_max = 1/‖S + (σ − 1)/2‖∞ (S − ½ = (S − T)/2 at σ = 0),
and the gain and phase intercepts of the disk D(α, σ) at σ = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ctrlrun.analysis.frequency import Loop, balanced_sensitivity_peak

__all__ = ["DISK_MARGINS", "DiskMargins", "disk_gain_margin_db", "disk_margins",
           "disk_phase_margin_deg"]

#: The disk-margin quantities a run reports (``DiskMargins`` field names).
DISK_MARGINS = ("disk_margin", "disk_gain_margin_db", "disk_phase_margin_deg",
                "disk_margin_rad_s")


@dataclass(frozen=True)
class DiskMargins:
    """The symmetric disk margin α, its gain (dB) and phase (deg) margins, where.

    ``disk_margin_rad_s`` is the frequency of the worst |S − T|/2 (inf when it is
    approached as ω → ∞). α ≥ 2 leaves the gain margin infinite.
    """

    disk_margin: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    disk_margin_rad_s: float


def disk_margins(loop: Loop) -> DiskMargins:
    """The symmetric (skew 0) disk margins of ``loop`` (Seiler et al. 2020)."""
    peak, omega = balanced_sensitivity_peak(loop)
    # |S − T| ≡ 0 (L ≡ 1: the loop never nears −1 however its gain moves) leaves α infinite.
    alpha = 0.0 if math.isinf(peak) else math.inf if peak == 0 else 1.0 / float(peak)
    return DiskMargins(alpha, disk_gain_margin_db(alpha), disk_phase_margin_deg(alpha), omega)


def disk_gain_margin_db(alpha: float) -> float:
    """20·log10((2 + α)/(2 − α)): the real-axis end of the disk (∞ for α ≥ 2)."""
    if alpha >= 2.0:
        return math.inf
    return 20.0 * math.log10((2.0 + alpha) / (2.0 - alpha))


def disk_phase_margin_deg(alpha: float) -> float:
    """2·atan(α/2) in degrees: where the disk meets the unit circle."""
    return math.degrees(2.0 * math.atan(alpha / 2.0))
