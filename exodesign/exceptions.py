"""The exceptions of exodesign: one base class, one subclass per family of bad input.

Every message is one line that names the file, row, column, field or name concerned and
what was expected, so that the command line can print it as is.
"""

from __future__ import annotations


class ExodesignError(Exception):
    """Base class of every error raised on purpose by exodesign."""


class DeviceError(ExodesignError):
    """A device (URDF + spec) is malformed, or a setting does not fit the device."""


class TrialError(ExodesignError):
    """A trial or points file, or an in-memory trial, is malformed.

    Attributes:
        path: the file concerned, when there is one.
        row: 1-based line number in the file, when known.
        column: the column name, when known.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | None = None,
        row: int | None = None,
        column: str | None = None,
    ) -> None:
        self.path = path
        self.row = row
        self.column = column
        where = []
        if path is not None:
            where.append(str(path))
        if row is not None:
            where.append(f"row {row}")
        if column is not None:
            where.append(f"column {column!r}")
        super().__init__(f"{', '.join(where)}: {message}" if where else message)


class FitError(ExodesignError):
    """A COR fit cannot give an answer (degenerate data, no convergence)."""


class SimulationError(ExodesignError):
    """A simulation was asked for with an unknown protocol, error model or bad parameter."""


class AdjustmentError(ExodesignError):
    """An adjustment problem is ill-posed (NaN COR, unknown axis, unobservable component)."""


class PopulationError(ExodesignError):
    """A population file or model is malformed."""


class SolverError(ExodesignError):
    """A convex solver (Clarabel through cvxpy) failed to return an optimal solution."""


class VisualisationError(ExodesignError):
    """A scene or figure cannot be made from what was given (shapes, NaN, missing browser)."""


class OutputError(ExodesignError):
    """An output file cannot be written (missing folder, no permission)."""


class MocapError(ExodesignError):
    """A motion-capture file or a functional joint-centre computation is unusable."""


class ResourceError(ExodesignError):
    """An input asks for more memory than the machine has (refused up front, with an estimate)."""


class UnreachableTargetError(PopulationError):
    """No ranges within the allowed growth reach the accommodation target.

    Attributes:
        target: the accommodation asked for (weighted fraction).
        best_fraction: the most any ranges within the growth accommodate.
    """

    def __init__(self, message: str, *, target: float, best_fraction: float) -> None:
        self.target = target
        self.best_fraction = best_fraction
        super().__init__(message)
