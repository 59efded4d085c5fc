"""What decides a proposal backend's output, as the proposal cache hashes it (`proposer_identity`).

Free of the backends and executors: the stages after the masks stage check their cache with
it without importing a proposer.
"""

import functools
import hashlib
from dataclasses import asdict
from pathlib import Path

from binpick.core.code import code_sha256
from binpick.core.config import ProposalsConfig

BACKEND_MODULES = {  # the module of each backend
    "geometric": "binpick/proposals/geometric.py",
    "sam": "binpick/proposals/sam.py",
    "sam_prompted": "binpick/proposals/sam.py",
    "sam2": "binpick/proposals/sam2.py",
}
VALUE_ONLY_SOURCES = frozenset({"binpick/core/config.py"})  # the schema: the configuration's values are hashed instead


@functools.cache
def file_sha256(path: Path, size: int, mtime_ns: int) -> str:
    """SHA-256 of the file at `path`, computed once per size and modification time (a checkpoint
    is hundreds of megabytes, and several stages ask)."""
    with open(path, "rb") as stream:
        return hashlib.file_digest(stream, "sha256").hexdigest()


def proposer_identity(config: ProposalsConfig) -> dict:
    """What decides a backend's output, as the proposal cache hashes it.

    The checked configuration, the SHA-256 of the backend's import closure
    (`binpick.core.code.module_closure`, less the schema `VALUE_ONLY_SOURCES`), so that a code
    change invalidates the cache as a configuration change does, and for SAM and SAM 2 the SHA-256 of the
    checkpoint file when it exists (a new model at the same path is a new proposer).
    """
    identity = {
        "config": asdict(config),
        "code_sha256": code_sha256(BACKEND_MODULES[config.backend], VALUE_ONLY_SOURCES),
    }
    checkpoint = Path(config.checkpoint).expanduser() if getattr(config, "checkpoint", None) else None
    if checkpoint is not None and checkpoint.is_file():
        stat = checkpoint.stat()
        identity["checkpoint_sha256"] = file_sha256(checkpoint.resolve(), stat.st_size, stat.st_mtime_ns)
    return identity
