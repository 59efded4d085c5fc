"""Results computed once: a content-addressed store of deterministic results.

A physics trial, the lift snapshots of a pick and a bin-clearing frame's analysis are pure
functions of their inputs. A `Memo` keeps each under the SHA-256 of its key: a description
of everything that decides it (the inputs, the settings, and the SHA-256 of the code that
computes it with the versions of the libraries that code loads,
`binpick.core.code.code_and_libraries_sha256`), as nested dicts, lists, numbers, strings,
NumPy arrays and dataclasses (`key_sha256`). A result is computed once per key, whichever
stage, weight configuration, DVC experiment or clone asks for it; installing a library the
code does not load (the test extras' torch and Ray) keeps every key.

A stored result is the result computed afresh (the tests check it byte for byte), so the
store is neither a DVC input nor an output: emptying it changes how long a run takes,
never what it writes. It lives outside the workspace, so that DVC's temporary experiment
folders share it: `$BINPICK_CACHE_DIR`, else `$XDG_CACHE_HOME/binpick`, else
`~/.cache/binpick`. One file per result, `<kind>/<first 2 hex digits>/<SHA-256>.pickle`,
written atomically (`binpick.core.files.write_atomically`); a file that cannot be read back
is a miss, computed again and rewritten.
"""

import dataclasses
import hashlib
import json
import logging
import os
import pickle
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from binpick.core.files import write_atomically

logger = logging.getLogger(__name__)
T = TypeVar("T")


def memo_dir() -> Path:
    """The store's folder (module docstring)."""
    if os.environ.get("BINPICK_CACHE_DIR"):
        return Path(os.environ["BINPICK_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "binpick"


def canonical(value: Any) -> Any:
    """`value` as JSON-serialisable data that two equal values share: arrays by dtype, shape and
    the SHA-256 of their bytes, data frames by their columns, dtypes and pandas' hash of each
    row, dataclasses as dicts, tuples as lists, paths as strings. A canonical value is its own
    canonical form, so a key part that many keys share (a frame, a scene) can be made canonical
    once and put in each key as it is: the keys' SHA-256 stay the same."""
    if isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value)
        return {"ndarray": [array.dtype.str, list(array.shape), hashlib.sha256(array.tobytes()).hexdigest()]}
    if isinstance(value, np.generic):
        return value.item()
    pd = sys.modules.get("pandas")  # a data frame exists only once pandas is loaded: a key without one does not load it
    if pd is not None and isinstance(value, pd.DataFrame):
        rows = pd.util.hash_pandas_object(value, index=True).to_numpy()
        return {"DataFrame": [[str(c) for c in value.columns], [str(t) for t in value.dtypes], canonical(rows)]}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {type(value).__name__: {f.name: canonical(getattr(value, f.name)) for f in dataclasses.fields(value)}}
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [canonical(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, bool | int | float | str):
        return value
    raise TypeError(f"not a memo key part: {type(value).__name__}")


def key_sha256(key: Any) -> str:
    """SHA-256 of a key (module docstring); floats by their exact repr, dict keys sorted."""
    return hashlib.sha256(json.dumps(canonical(key), sort_keys=True, allow_nan=True).encode()).hexdigest()


class Memo:
    """The store (module docstring), with counts of what it answered from the store
    (`hits`) and what it computed (`misses`) per kind, for the stages' logs."""

    def __init__(self, root: Path | None = None) -> None:
        self.root = Path(root) if root is not None else memo_dir()
        self.hits: Counter[str] = Counter()
        self.misses: Counter[str] = Counter()
        self.unwritable: OSError | None = None  # the first write that failed

    def path(self, kind: str, digest: str) -> Path:
        return self.root / kind / digest[:2] / f"{digest}.pickle"

    def get(self, kind: str, key: Any, compute: Callable[[], T]) -> T:
        """The stored result of `kind` under `key`, or `compute()` stored."""
        path = self.path(kind, key_sha256(key))
        try:
            value = pickle.loads(path.read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError, IndexError, ValueError):
            value = compute()
            self.put(path, value)
            self.misses[kind] += 1
        else:
            self.hits[kind] += 1
        return value

    def put(self, path: Path, value: Any) -> None:
        """Store `value` at `path`. A store that cannot be written (read-only, full disk) costs
        only the computation next time: the first failure is logged as a warning, no result is lost."""
        try:
            write_atomically(path, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        except OSError as error:
            if self.unwritable is None:
                logger.warning("results computed once are not kept (%s): the next run computes them again", error)
            self.unwritable = error

    def summary(self) -> str:
        """`kind: H of N from the store` per kind asked, for a stage's log line."""
        kinds = sorted(set(self.hits) | set(self.misses))
        return ", ".join(f"{k}: {self.hits[k]} of {self.hits[k] + self.misses[k]} from {self.root}" for k in kinds)
