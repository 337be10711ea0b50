"""The size of a run, estimated before anything is allocated: steps, delay states, memory.

Pure arithmetic on the validated settings (no numerics are imported here). The limits
are documented in README.md ("Limits"); past one the experiment is refused with the
estimate and the setting to change.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

__all__ = [
    "MAX_DELAY_STATES",
    "MAX_SHIFTS",
    "MAX_STEPS",
    "MAX_VARIANTS",
    "RunSize",
    "delay_states",
    "format_bytes",
    "memory_limit_bytes",
    "run_size",
    "sweep_bytes",
]

# Simulation steps (duration / dt) one run may take.
MAX_STEPS = 50_000_000
# Shift-register states of the dead time (delay / dt): the engine copies them every step.
MAX_DELAY_STATES = 1_000_000
# State updates (steps × dead-time states): the engine shifts the whole register each step.
MAX_SHIFTS = 10_000_000_000
# Variants one sweep may have (grid points × samples).
MAX_VARIANTS = 1_000_000
# Where the machine's memory cannot be read, it is taken to be this (bytes).
_FALLBACK_MEMORY = 8 * 2**30
# Recorded signals are held about this many times over (engine buffers, result, files).
_COPIES = 3
# The compiled engine keeps the full state for this many steps at a time.
_STATE_BLOCK = 100
_FLOAT = 8


@dataclass(frozen=True)
class RunSize:
    """What a run will allocate: steps, dead-time states and an estimate in bytes."""

    steps: int
    delay_states: int
    signals: int
    memory_bytes: int


def delay_states(delay: float, dt: float) -> int:
    """Whole samples of dead time ``delay`` (s) at step ``dt`` (s): the register length."""
    return math.floor(delay / dt + 1e-9)


def run_size(duration: float, dt: float, delay: float, n_states: int, n_inputs: int,
             n_outputs: int, n_internals: int) -> RunSize:
    """Estimate a run of ``duration`` s at step ``dt`` s of a plant with ``delay`` s.

    Samples written: every step records t, r, y, the measured y, u, the plant states
    and the controller's internals (and the disturbances and noise that drive it).
    The state of the loop, dead-time register included, is held for a block of steps.
    """
    steps = math.ceil(duration / dt - 1e-9)
    register = (delay_states(delay, dt) + 1) * n_inputs
    signals = 1 + 4 * n_outputs + 2 * n_inputs + n_states + n_internals
    samples = (steps + 1) * signals * _COPIES
    state = (n_states + register + n_internals) * (_STATE_BLOCK + 2)
    return RunSize(steps, register - n_inputs, signals, _FLOAT * (samples + state))


def memory_limit_bytes() -> int:
    """Half the machine's physical memory (8 GiB assumed where it cannot be read)."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = _FALLBACK_MEMORY
    return (total if total > 0 else _FALLBACK_MEMORY) // 2


def format_bytes(size: float) -> str:
    """``size`` in the largest binary unit that keeps it >= 1, e.g. ``268 GiB``."""
    units = ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB", "ZiB", "YiB")
    power = min(int(math.log(max(size, 1.0), 1024)), len(units) - 1)
    return f"{size / 1024**power:.3g} {units[power]}"


def sweep_bytes(variants: int, steps: int) -> int:
    """Memory of a sweep's recorded responses: t and y of ``steps`` + 1 samples each."""
    return _FLOAT * 2 * variants * (steps + 1)
