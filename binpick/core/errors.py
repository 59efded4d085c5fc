"""The one error type raised for broken input data."""

from pathlib import Path


class DatasetError(ValueError):
    """A dataset file is missing or malformed.

    The message always names the offending file and what is wrong with it.
    """

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __reduce__(self) -> tuple:
        return DatasetError, (self.path, self.problem)  # raised in a worker process, raised again in its parent
