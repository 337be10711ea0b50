"""The one error hierarchy of ctrlrun.

``SpecError`` means the experiment is invalid and ``OutputError`` that an output path
holds data ctrlrun did not write, ``OptionError`` that command-line options cannot be
honoured (the CLI exits 2 for all three); ``RunError`` means
a valid experiment could not be carried out (the CLI exits 3). Each numerical trouble
has its own ``RunError`` subclass so callers can catch exactly what they handle.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "CtrlrunError",
    "CtrlrunWarning",
    "DesignError",
    "ExecutorError",
    "HinfSynthesisError",
    "IdentificationError",
    "IllPosedLoopError",
    "InfeasibleError",
    "Issue",
    "NoStableTuningError",
    "NumericalRangeError",
    "OptionError",
    "OutputError",
    "RiccatiError",
    "RunError",
    "SimulationDivergedError",
    "SpecError",
    "UncontrollableError",
    "UnobservableError",
]


class CtrlrunError(Exception):
    """Root of every error ctrlrun raises on purpose."""


class CtrlrunWarning(UserWarning):
    """A recoverable caveat (Padé used in analysis, a margin undefined); listed in reports."""


@dataclass(frozen=True)
class Issue:
    """One problem found in an experiment file, located 1-based in the source."""

    file: str
    line: int
    column: int
    field: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}: {self.field}: {self.message}"


class SpecError(CtrlrunError, ValueError):
    """The experiment is invalid; holds every issue found, sorted by position."""

    def __init__(self, issues: list[Issue]) -> None:
        self.issues = sorted(issues, key=lambda issue: (issue.file, issue.line, issue.column))
        super().__init__("\n".join(str(issue) for issue in self.issues))

    @classmethod
    def from_message(cls, field: str, message: str, file: str = "<command line>") -> SpecError:
        """One issue about a command-line value (no file position to give)."""
        return cls([Issue(file, 1, 1, field, message)])

    @property
    def first(self) -> Issue:
        """The issue nearest the top of the file."""
        return self.issues[0]

    @property
    def file(self) -> str:
        return self.first.file

    @property
    def line(self) -> int:
        return self.first.line

    @property
    def column(self) -> int:
        return self.first.column

    @property
    def field(self) -> str:
        return self.first.field


class OutputError(CtrlrunError, ValueError):
    """An output path ctrlrun may not replace; the message names it and says why.

    Raised before anything is written (and, where the CLI can, before running):
    ctrlrun replaces only what it wrote itself, unchanged.
    """


class OptionError(CtrlrunError, ValueError):
    """Command-line options that cannot be honoured as given (exit 2): two that exclude
    each other, or one needing an optional extra that is not installed."""


class RunError(CtrlrunError, RuntimeError):
    """A valid experiment failed while running; ``stage`` and time ``t`` (s) say where."""

    def __init__(self, message: str, *, stage: str, t: float | None = None) -> None:
        self.stage = stage
        self.t = t
        super().__init__(message)


class SimulationDivergedError(RunError):
    """The simulated loop produced a non-finite or runaway signal."""


class InfeasibleError(RunError):
    """An optimisation-based controller found no feasible input."""


class SolverFailedError(RunError):
    """An optimisation-based controller's solver failed (iteration limit, numerical
    trouble) where no fallback policy was asked for."""


class UncontrollableError(RunError):
    """A design needed a controllable (or observable) pair and did not get one."""


class UnobservableError(UncontrollableError):
    """An observer needed an observable (or detectable) pair (A, C) and did not get one.

    The dual of an uncontrollable pair — (A, C) is unobservable when (Aᵀ, Cᵀ) is
    uncontrollable — so catching ``UncontrollableError`` catches both. A run error, not a
    spec error: the file is well formed; its numbers admit no observer.
    """


class ExecutorError(RunError):
    """Where the runs were sent failed: a Dask scheduler unreachable, a worker died."""


class DesignError(RunError):
    """A gain design that cannot be done as asked (no N̄ exists, a pole repeated too often)."""


class HinfSynthesisError(RunError):
    """H∞ synthesis found no controller (no finite γ, a slycot failure) or cannot run
    (slycot missing)."""


class RiccatiError(RunError):
    """An algebraic Riccati equation has no stabilising solution."""


class IllPosedLoopError(RunError):
    """1 + L(∞) = 0: the feedback loop is algebraic and has no proper closed loop."""


class NumericalRangeError(RunError):
    """A model's numbers leave the floating-point range (sampling a very fast mode)."""


class IdentificationError(RunError):
    """A tuning step could not read the plant (not self-regulating, no crossover, ...)."""


class NoStableTuningError(RunError):
    """A tuning asked for gives no stable loop (the sampled loop as simulated)."""
