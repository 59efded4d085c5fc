"""Running a proposal backend over a dataset with the per-frame cache (the `masks` stage's logic)."""

import hashlib
import logging
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from tqdm import tqdm

from binpick.core.config import GeometricConfig, ProposalsConfig, SamConfig
from binpick.core.files import remove_leftover_temporaries
from binpick.core.frame import Frame
from binpick.core.paths import set_aside_proposals_dir
from binpick.proposals.cache import (
    CorruptCacheError,
    cache_path,
    config_hash,
    corrupt_set_aside_name,
    frame_content_hash,
    load_cached,
    set_aside,
    set_aside_name,
    stated_set_aside_name,
    write_cached,
)
from binpick.proposals.records import MaskRecord

logger = logging.getLogger(__name__)

Propose = Callable[[Frame], list[MaskRecord]]

BACKEND_SOURCES = {  # library files whose code decides a backend's proposals, relative to binpick/
    "geometric": ("proposals/geometric.py", "core/depth.py", "proposals/records.py", "core/rle.py"),
    "sam": ("proposals/sam.py", "proposals/records.py", "core/rle.py"),
    "sam_prompted": ("proposals/sam.py", "core/depth.py", "proposals/records.py", "core/rle.py"),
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
    """What a run over a dataset did: frame ids per outcome, names of removed temporary files."""

    computed: list[str] = field(default_factory=list)  # proposed in this run
    reused: list[str] = field(default_factory=list)  # cache file valid for this frame content and proposer
    restored: list[str] = field(default_factory=list)  # cache file moved back from the set-aside folder
    corrupt: list[str] = field(default_factory=list)  # cache file corrupt: set aside, then restored or computed
    outdated: list[str] = field(default_factory=list)  # cache file of other frame content or proposer: set aside
    stale: list[str] = field(default_factory=list)  # no longer in the dataset: cache file set aside
    removed_temporaries: list[str] = field(default_factory=list)  # left by failed writes of an earlier run
    seconds: dict[str, float] = field(default_factory=dict)  # proposer wall time per computed frame


def usable_set_aside_file(path: Path, frame_hash: str, proposer_hash: str, image_size: tuple[int, int]) -> bool:
    """Whether a set-aside cache file exists and is valid for this frame content and proposer
    (a corrupt one is logged and stays where it is)."""
    try:
        return load_cached(path, frame_hash, proposer_hash, image_size) is not None
    except CorruptCacheError as exc:
        logger.warning("%s; not restored", exc)
        return False


def propose_dataset(frames_ids: list[str], load_frame: Callable[[str], Frame], propose: Propose,
                    proposer_key: dict, cache_dir: Path) -> ProposalRun:
    """Proposals of every frame, computed only where neither the cache folder nor its
    set-aside folder holds them for this content and config.

    `proposer_key` identifies the proposer (see `proposer_identity`); it is hashed and
    stored with every frame's records. Temporary files left by failed writes of an earlier
    run are removed first. No cache file is deleted: one that is corrupt (logged), made from
    other frame content or another proposer, or of a frame no longer in the dataset is
    moved to the set-aside folder (`set_aside_proposals_dir`) under a name keyed by its
    content; a frame whose cache file is missing or unusable gets its file of this content
    and proposer back from there if it is kept, and is proposed otherwise. The cache folder
    so holds exactly the dataset's frames.
    """
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    set_aside_dir = set_aside_proposals_dir(cache_dir)
    proposer_hash = config_hash(proposer_key)
    run = ProposalRun(removed_temporaries=remove_leftover_temporaries(cache_dir))
    if run.removed_temporaries:
        logger.warning("%s: removed %d leftover temporary files of writes that failed in an earlier run",
                       cache_dir, len(run.removed_temporaries))
    for frame_id in tqdm(frames_ids, desc="proposals", unit="frame"):
        frame = load_frame(frame_id)
        frame_hash = frame_content_hash(frame)
        path = cache_path(cache_dir, frame_id)
        try:
            cached = load_cached(path, frame_hash, proposer_hash, frame.shape)
        except CorruptCacheError as exc:
            logger.warning("%s; set aside", exc)
            set_aside(path, set_aside_dir, corrupt_set_aside_name(path))
            run.corrupt.append(frame_id)
            cached = None
        if cached is not None:
            run.reused.append(frame_id)
            continue
        if path.exists():  # made from other frame content or another proposer
            set_aside(path, set_aside_dir, stated_set_aside_name(path))
            run.outdated.append(frame_id)
        kept = set_aside_dir / set_aside_name(frame_id, frame_hash, proposer_hash)
        if usable_set_aside_file(kept, frame_hash, proposer_hash, frame.shape):
            os.replace(kept, path)
            run.restored.append(frame_id)
            continue
        start = time.perf_counter()
        records = propose(frame)
        run.seconds[frame_id] = time.perf_counter() - start
        write_cached(path, frame_id, frame_hash, proposer_hash, proposer_key, records)
        run.computed.append(frame_id)
    wanted = {cache_path(cache_dir, f).name for f in frames_ids}
    for stale in sorted(cache_dir.glob("*.json")):
        if stale.name not in wanted:
            set_aside(stale, set_aside_dir, stated_set_aside_name(stale))
            run.stale.append(stale.stem)
    logger.info("proposals in %s: %d computed, %d reused from cache, %d restored from %s; set aside there: "
                "%d of other frame content or proposer, %d corrupt, %d no longer in the dataset",
                cache_dir, len(run.computed), len(run.reused), len(run.restored), set_aside_dir,
                len(run.outdated), len(run.corrupt), len(run.stale))
    return run
