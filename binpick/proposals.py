"""Running a proposal backend over a dataset with the per-frame cache (the `masks` stage's logic)."""

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from binpick.frame import Frame
from binpick.proposal_cache import (
    CorruptCacheError,
    cache_path,
    config_hash,
    frame_content_hash,
    load_cached,
    write_cached,
)
from binpick.records import MaskRecord

logger = logging.getLogger(__name__)

Propose = Callable[[Frame], list[MaskRecord]]
BACKENDS = ("geometric", "sam", "sam_prompted")


def build_proposer(cfg: DictConfig) -> tuple[Propose, dict]:
    """The `propose` function of the backend `cfg.backend` and its full, checked configuration.

    The configuration is merged onto the backend's schema (unknown keys and wrong types
    are rejected, naming the key); the returned dict is what the cache hashes. The SAM
    backends import torch only when chosen.
    """
    backend = cfg.get("backend")
    if backend == "geometric":
        from binpick.geometric import GeometricConfig, GeometricProposer

        checked = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(GeometricConfig), cfg))
        return GeometricProposer(checked).propose, OmegaConf.to_container(OmegaConf.structured(checked))
    if backend in ("sam", "sam_prompted"):
        from binpick.sam_proposers import SamAutomaticProposer, SamConfig, SamPromptedConfig, SamPromptedProposer

        schema, proposer = (SamConfig, SamAutomaticProposer) if backend == "sam" else (SamPromptedConfig, SamPromptedProposer)
        merged = OmegaConf.merge(OmegaConf.structured(schema), cfg)
        return proposer.from_config(merged).propose, OmegaConf.to_container(merged)
    raise ValueError(f"proposals.backend must be one of {list(BACKENDS)}, got {backend!r}")


@dataclass
class ProposalRun:
    """What a run over a dataset did, frame ids per outcome."""

    computed: list[str] = field(default_factory=list)
    reused: list[str] = field(default_factory=list)
    corrupt_recomputed: list[str] = field(default_factory=list)
    removed_stale: list[str] = field(default_factory=list)


def propose_dataset(frames_ids: list[str], load_frame: Callable[[str], Frame], propose: Propose,
                    proposer_config: dict, cache_dir: Path) -> ProposalRun:
    """Proposals of every frame, computed only where the cache lacks them for this content and config.

    A corrupt cache file is reported (logged and listed) and recomputed. Cache files of
    frames that are no longer in the dataset are removed, so the folder holds exactly
    the dataset's frames.
    """
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    proposer_hash = config_hash(proposer_config)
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
        seconds = time.perf_counter() - start
        write_cached(path, frame_id, frame_hash, proposer_hash, proposer_config, records, seconds)
        run.computed.append(frame_id)
    wanted = {cache_path(cache_dir, f).name for f in frames_ids}
    for stale in sorted(cache_dir.glob("*.json")):
        if stale.name not in wanted:
            stale.unlink()
            run.removed_stale.append(stale.stem)
    logger.info("proposals in %s: %d computed, %d reused from cache, %d corrupt files recomputed, %d stale removed",
                cache_dir, len(run.computed), len(run.reused), len(run.corrupt_recomputed), len(run.removed_stale))
    return run
