"""Exceptions that name the file, line or row, the value and what was expected."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DataError", "Problem", "CohortError", "STRICT_ENV"]


class DataError(ValueError):
    """Bad input data.

    Parameters
    ----------
    message : str
        What is wrong, with the value found and what was expected.
    source : str, optional
        The file (or other origin) the data came from.
    location : str, optional
        Where in it, e.g. ``"line 12"`` or ``"row 3, column 'age'"``.
    """

    def __init__(self, message: str, source: str = "", location: str = ""):
        self.message = message
        self.source = str(source)
        self.location = location
        where = ": ".join(p for p in (self.source, self.location) if p)
        super().__init__(f"{where}: {message}" if where else message)


@dataclass(frozen=True)
class Problem:
    """One problem found while validating a table (a row of a readable error)."""

    row: int | None
    column: str | None
    value: object
    expected: str

    def __str__(self) -> str:
        where = []
        if self.row is not None:
            where.append(f"row {self.row}")
        if self.column is not None:
            where.append(f"column {self.column!r}")
        head = ", ".join(where) or "table"
        return f"{head}: value {self.value!r}: expected {self.expected}"


class CohortError(DataError):
    """All the problems of a cohort table, collected into one error."""

    def __init__(self, problems: list[Problem], source: str = ""):
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{len(self.problems)} problem(s) found:\n{lines}", source=source)


#: Environment variable: when set to anything but ``""`` or ``"0"`` (the test
#: suite sets it), an unexpected exception -- a bug, not bad data -- propagates
#: where biomotion would otherwise report it and carry on (a failed trial of a
#: cohort, the command line's last-resort message).
STRICT_ENV = "BIOMOTION_STRICT"
#: Failures of the input or the machine: reported, and never a sign of a bug.
DATA_ERRORS: tuple[type[BaseException], ...] = (DataError, OSError, MemoryError)


def strict_mode() -> bool:
    """Whether :data:`STRICT_ENV` asks for unexpected exceptions to propagate."""
    import os  # noqa: PLC0415

    return os.environ.get(STRICT_ENV, "") not in ("", "0")


def raise_if_bug(exc: BaseException) -> None:
    """Re-raise ``exc`` when it is not one of :data:`DATA_ERRORS` and strict mode is on.

    Call it in a handler that catches every exception to report and skip one
    failure (``except Exception as exc: raise_if_bug(exc); report(exc)``): in
    use, any failure of one trial is reported and the rest carry on; in the
    tests, a programming error still fails loudly with its traceback.
    """
    if not isinstance(exc, DATA_ERRORS) and strict_mode():
        raise exc
