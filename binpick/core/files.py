"""Writing a file atomically: the one place that names, writes and removes temporary files."""

import os
from pathlib import Path

TEMPORARY_MARK = ".tmp-"  # a temporary file is `.NAME.tmp-PID` beside the file NAME it becomes


def temporary_path(path: Path) -> Path:
    """The temporary file `write_atomically` writes before renaming it to `path`."""
    return path.with_name(f".{path.name}{TEMPORARY_MARK}{os.getpid()}")


def write_atomically(path: Path, data: bytes) -> None:
    """Write `data` to `path` through a temporary file in the same folder and a rename, so
    that a reader finds the old file or the new one, never part of one.

    On any failure (disk full, file-size limit, interrupt) the temporary file is removed and
    the error raised again; an OSError is raised again as an OSError of the same errno
    that names `path`.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = temporary_path(path)
    try:
        temporary.write_bytes(data)
        os.replace(temporary, path)
    except BaseException as exc:
        temporary.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise


def remove_leftover_temporaries(folder: Path) -> list[str]:
    """Remove the temporary files that writes which died without cleaning up (killed, power
    lost) left in `folder`; their names, sorted ([] when the folder does not exist)."""
    leftovers = sorted(Path(folder).glob(f".*{TEMPORARY_MARK}*"))
    for leftover in leftovers:
        leftover.unlink()
    return [leftover.name for leftover in leftovers]
