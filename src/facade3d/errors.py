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

    def __reduce__(self):
        # Rebuilt from its own arguments, so it crosses process boundaries (a multiprocessing pool
        # whose worker raised one otherwise hangs: unpickling ValueError's args fails in the parent).
        return type(self), (self.path, self.problem, self.row)


class InputErrors(ValueError):
    """Several input problems found at once, reported together."""

    def __init__(self, errors: list[InputError]) -> None:
        self.errors = list(errors)
        lines = "\n".join(f"  - {e}" for e in self.errors)
        super().__init__(f"{len(self.errors)} input problem(s):\n{lines}")

    def __reduce__(self):
        return type(self), (self.errors,)
