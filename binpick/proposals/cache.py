"""Proposals cached once per frame: one JSON file of mask records per frame.

A cache file holds the records together with two content hashes: of the frame (its
pixels) and of the proposer (its configuration and code, `binpick.proposals.proposer_identity`). A file is reused only when it parses, follows
the record schema and both hashes match; otherwise it is recomputed. Files are written
atomically (temporary file, then rename), so an interrupted run leaves either the old
file or the new one, never half of one.
"""

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binpick.core.errors import DatasetError
from binpick.core.frame import Frame
from binpick.proposals.records import MaskRecord, validate_record

CACHE_FORMAT = 2  # 2: no proposer seconds in the file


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


def write_cached(path: Path, frame_id: str, frame_hash: str, proposer_hash: str, proposer_key: dict,
                 records: list[MaskRecord]) -> None:
    """Write a frame's proposals atomically. The file holds no timing, so that the same
    frame and proposer always give the same bytes."""
    data = {
        "format": CACHE_FORMAT, "frame_id": frame_id, "frame_hash": frame_hash,
        "proposer_hash": proposer_hash, "proposer": proposer_key, "records": records,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    temporary.write_text(json.dumps(data))
    os.replace(temporary, path)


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
