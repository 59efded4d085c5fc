"""Running a proposal backend over a dataset with the per-frame cache (the `masks` stage's logic)."""

import hashlib
import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from tqdm import tqdm

from binpick.core.config import GeometricConfig, ProposalsConfig, SamConfig
from binpick.core.frame import Frame
from binpick.proposals.cache import (
    CorruptCacheError,
    cache_path,
    config_hash,
    frame_content_hash,
    load_cached,
    write_cached,
)
from binpick.proposals.records import MaskRecord

logger = logging.getLogger(__name__)

Propose = Callable[[Frame], list[MaskRecord]]

BACKEND_SOURCES = {  # library files whose code decides a backend's proposals, relative to binpick/
    "geometric": ("proposals/geometric.py", "core/depth.py", "proposals/records.py"),
    "sam": ("proposals/sam.py", "proposals/records.py"),
    "sam_prompted": ("proposals/sam.py", "core/depth.py", "proposals/records.py"),
}


def proposer_identity(config: ProposalsConfig) -> dict:
    """What decides a backend's output, as the proposal cache hashes it.

    The checked configuration plus the SHA-256 of the backend's source files, so that a
    code change invalidates the cache as a configuration change does.
    """
    package = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for name in BACKEND_SOURCES[config.backend]:
        digest.update((package / name).read_bytes())
    return {"config": asdict(config), "code_sha256": digest.hexdigest()}


def build_proposer(config: ProposalsConfig) -> Propose:
    """The `propose` function of the configured backend.

    The SAM backends import torch and load the checkpoint only when chosen.
    """
    if isinstance(config, GeometricConfig):
        from binpick.proposals.geometric import GeometricProposer

        return GeometricProposer(config).propose
    from binpick.proposals.sam import SamAutomaticProposer, SamPromptedProposer

    proposer = SamAutomaticProposer if isinstance(config, SamConfig) else SamPromptedProposer
    return proposer.from_config(config).propose


@dataclass
class ProposalRun:
    """What a run over a dataset did, frame ids per outcome."""

    computed: list[str] = field(default_factory=list)
    reused: list[str] = field(default_factory=list)
    corrupt_recomputed: list[str] = field(default_factory=list)
    removed_stale: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)  # proposer wall time per computed frame


def propose_dataset(frames_ids: list[str], load_frame: Callable[[str], Frame], propose: Propose,
                    proposer_key: dict, cache_dir: Path) -> ProposalRun:
    """Proposals of every frame, computed only where the cache lacks them for this content and config.

    `proposer_key` identifies the proposer (see `proposer_identity`); it is hashed and
    stored with every frame's records. A corrupt cache file is reported (logged and listed) and recomputed. Cache files of
    frames that are no longer in the dataset are removed, so the folder holds exactly
    the dataset's frames.
    """
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    proposer_hash = config_hash(proposer_key)
    run = ProposalRun()
    for frame_id in tqdm(frames_ids, desc="proposals", unit="frame"):
        frame = load_frame(frame_id)
        frame_hash = frame_content_hash(frame)
        path = cache_path(cache_dir, frame_id)
        try:
            cached = load_cached(path, frame_hash, proposer_hash, frame.shape)
        except CorruptCacheError as exc:
            logger.warning("%s; recomputing", exc)
            run.corrupt_recomputed.append(frame_id)
            cached = None
        if cached is not None:
            run.reused.append(frame_id)
            continue
        start = time.perf_counter()
        records = propose(frame)
        run.seconds[frame_id] = time.perf_counter() - start
        write_cached(path, frame_id, frame_hash, proposer_hash, proposer_key, records)
        run.computed.append(frame_id)
    wanted = {cache_path(cache_dir, f).name for f in frames_ids}
    for stale in sorted(cache_dir.glob("*.json")):
        if stale.name not in wanted:
            stale.unlink()
            run.removed_stale.append(stale.stem)
    logger.info("proposals in %s: %d computed, %d reused from cache, %d corrupt files recomputed, %d stale removed",
                cache_dir, len(run.computed), len(run.reused), len(run.corrupt_recomputed), len(run.removed_stale))
    return run
