"""The package's exceptions: one base class, one subclass per kind of failure."""

from __future__ import annotations

from pathlib import Path
from typing import Any


class DrakeImitError(Exception):
    """Base class of every error this package raises on purpose."""


class InputError(DrakeImitError):
    """Bad input: a file, a field or a value that cannot be used.

    The message is one line that names the file, the field and the value, so the
    command line can print it as it is and exit with status 2.
    """

    @classmethod
    def at(
        cls, source: str | Path | None, field: str | None, value: Any, expected: str
    ) -> InputError:
        """Build the standard message ``"<file>: <field> = <value>: expected <...>"``."""
        where = str(source) if source is not None else "<input>"
        if field:
            where += f": {field}"
        shown = repr(value)
        if len(shown) > 80:
            shown = shown[:77] + "..."
        return cls(f"{where} = {shown}: expected {expected}")


class ModelError(InputError):
    """A robot or demonstrator model file is missing or malformed."""


class SolveError(DrakeImitError):
    """A solver failed. Carries what is needed to inspect the failure.

    Attributes
    ----------
    solver : str
        The solver's name.
    status : str
        The solver's own status string.
    program, result : object or None
        The Drake ``MathematicalProgram`` and ``MathematicalProgramResult``
        (or the scipy result), when there is one.
    """

    def __init__(
        self, message: str, *, solver: str, status: str, program: Any = None, result: Any = None
    ) -> None:
        super().__init__(message)
        self.solver = solver
        self.status = status
        self.program = program
        self.result = result


class UnreachableGoalError(DrakeImitError):
    """A goal lies out of the robot's reach; carries the best reach found.

    Attributes
    ----------
    best_distance_m : float
        The smallest hand-to-goal distance the arm can achieve, in metres.
    """

    def __init__(self, message: str, *, best_distance_m: float) -> None:
        super().__init__(message)
        self.best_distance_m = best_distance_m
