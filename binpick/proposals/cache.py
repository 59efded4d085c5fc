"""Proposals cached once per frame: one JSON file of mask records per frame.

A cache file holds the records together with two content hashes: of the frame (its
pixels) and of the proposer (its configuration and code,
`binpick.proposals.runner.proposer_identity`). A file is reused only when it parses,
follows the record schema and both hashes match; otherwise it is restored from the
set-aside folder (when a file there matches) or recomputed. Files are written
atomically (`binpick.core.files.write_atomically`), so an interrupted run leaves either the
old file or the new one, never half of one, and the same frame and proposer always give
the same bytes.

A cache file is never deleted: one that cannot be used is moved to the set-aside folder
(`binpick.core.paths.set_aside_proposals_dir`) under a name keyed by its content, from
where it is moved back when its frame content and proposer come back.
"""

import hashlib
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binpick.core.errors import DatasetError
from binpick.core.files import write_atomically
from binpick.core.frame import Frame
from binpick.proposals.records import MaskRecord, validate_record

CACHE_FORMAT = 2  # 2: no proposer seconds in the file
NAME_HEX_DIGITS = 16  # of each SHA-256 in the name of a set-aside cache file
SHA256_HEX = re.compile("[0-9a-f]{64}")


def frame_content_hash(frame: Frame) -> str:
    """SHA-256 of the frame's pixels (rgb, depth in metres with NaN as missing) and size."""
    digest = hashlib.sha256()
    digest.update(repr((frame.rgb.shape, frame.depth_m.shape)).encode())
    digest.update(np.ascontiguousarray(frame.rgb).tobytes())
    digest.update(np.nan_to_num(frame.depth_m.astype(np.float32), nan=-1.0).tobytes())
    return digest.hexdigest()


def config_hash(proposer_key: dict) -> str:
    """SHA-256 of what identifies a proposer (a JSON-serialisable dict), key order ignored."""
    return hashlib.sha256(json.dumps(proposer_key, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class CachedProposals:
    records: list[MaskRecord]


class CorruptCacheError(ValueError):
    """A cache file exists but cannot be trusted (unparseable, truncated, schema broken)."""


def cache_path(cache_dir: Path, frame_id: str) -> Path:
    return Path(cache_dir) / f"{frame_id}.json"


def load_cached(path: Path, frame_hash: str, proposer_hash: str, image_size: tuple[int, int]) -> CachedProposals | None:
    """The cached proposals of a frame, None when absent or made from other content/config.

    Raises CorruptCacheError when the file exists but is not a valid cache file.
    """
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        if data.get("format") != CACHE_FORMAT:
            raise ValueError(f"unknown cache format {data.get('format')!r}")
        if data["frame_hash"] != frame_hash or data["proposer_hash"] != proposer_hash:
            return None
        records = data["records"]
        if not isinstance(records, list):
            raise ValueError("records is not a list")
        for record in records:
            validate_record(record, image_size)
        return CachedProposals(records)
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, AttributeError, ValueError) as exc:
        raise CorruptCacheError(f"{path}: corrupt proposal cache ({type(exc).__name__}: {exc})") from None


def write_cached(
    path: Path, frame_id: str, frame_hash: str, proposer_hash: str, proposer_key: dict, records: list[MaskRecord]
) -> None:
    """Write a frame's proposals atomically. The file holds nothing run-dependent (no timing)
    and its keys are sorted, so that the same frame and proposer always give the same bytes.

    Raises OSError naming `path` when the write fails (the temporary file is removed).
    """
    data = {
        "format": CACHE_FORMAT,
        "frame_id": frame_id,
        "frame_hash": frame_hash,
        "proposer_hash": proposer_hash,
        "proposer": proposer_key,
        "records": records,
    }
    write_atomically(path, json.dumps(data, sort_keys=True).encode())


def set_aside_name(frame_id: str, frame_hash: str, proposer_hash: str) -> str:
    """The name in the set-aside folder of a frame's cache file made from this frame content
    and proposer: `<frame_id>.<frame hash>.<proposer hash>.json`, 16 hex digits of each."""
    return f"{frame_id}.{frame_hash[:NAME_HEX_DIGITS]}.{proposer_hash[:NAME_HEX_DIGITS]}.json"


def corrupt_set_aside_name(path: Path) -> str:
    """The name in the set-aside folder of a corrupt cache file: `<frame_id>.corrupt-<16 hex
    digits of the SHA-256 of its bytes>.json`, distinct for distinct bytes."""
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return f"{path.stem}.corrupt-{digest[:NAME_HEX_DIGITS]}.json"


def stated_set_aside_name(path: Path) -> str:
    """The name in the set-aside folder of a cache file whose records are not checked: by the
    frame and proposer hashes it states (`set_aside_name`), or `corrupt_set_aside_name` when
    it states no two SHA-256 hex digests."""
    try:
        data = json.loads(path.read_bytes())
        hashes = (data["frame_hash"], data["proposer_hash"])
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError):
        return corrupt_set_aside_name(path)
    if not all(isinstance(value, str) and SHA256_HEX.fullmatch(value) for value in hashes):
        return corrupt_set_aside_name(path)
    return set_aside_name(path.stem, *hashes)


def set_aside(path: Path, set_aside_dir: Path, name: str) -> None:
    """Move a cache file into the set-aside folder as `name`; a file there of that name (of
    the same frame content and proposer, or the same bytes) is replaced."""
    set_aside_dir.mkdir(parents=True, exist_ok=True)
    os.replace(path, set_aside_dir / name)


def load_frame_proposals(cache_dir: Path, frame: Frame, proposer_hash: str) -> CachedProposals:
    """A frame's cached proposals for stages after the masks stage.

    Raises DatasetError naming the cache file when it is missing, stale (other frame
    content or proposer) or corrupt: the masks stage has to run first.
    """
    path = cache_path(cache_dir, frame.frame_id)
    try:
        cached = load_cached(path, frame_content_hash(frame), proposer_hash, frame.shape)
    except CorruptCacheError as exc:
        raise DatasetError(path, f"corrupt proposal cache ({exc}); run the masks stage") from None
    if cached is None:
        raise DatasetError(path, "no proposals for this frame content and proposer configuration; run the masks stage")
    return cached
