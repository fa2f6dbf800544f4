"""The error raised for bad user input."""

from __future__ import annotations

from os import PathLike


class InputError(ValueError):
    """Bad input: the message names the file, the row (when there is one) and the problem."""

    def __init__(self, path: str | PathLike[str], problem: str, row: int | str | None = None) -> None:
        self.path = str(path)
        self.row = row
        self.problem = problem
        where = self.path if row is None else f"{self.path}, {row}"
        super().__init__(f"{where}: {problem}")


class InputErrors(ValueError):
    """Several input problems found at once, reported together."""

    def __init__(self, errors: list[InputError]) -> None:
        self.errors = list(errors)
        lines = "\n".join(f"  - {e}" for e in self.errors)
        super().__init__(f"{len(self.errors)} input problem(s):\n{lines}")
