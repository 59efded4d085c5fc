"""Running a proposal backend over a dataset with the per-frame cache (the `masks` stage's logic)."""

import importlib
import logging
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

from tqdm import tqdm

from binpick.core.config import (
    ConfigValueError,
    ExecutorConfig,
    GeometricConfig,
    ProcessesExecutorConfig,
    ProposalsConfig,
    Sam2Config,
    SamConfig,
    SerialExecutorConfig,
)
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
from binpick.proposals.executors import (
    FrameExecutor,
    FrameResult,
    ProcessExecutor,
    Propose,
    RayExecutor,
    SerialExecutor,
    available_cores,
    proposer_input,
)

logger = logging.getLogger(__name__)


# sam2 is a source archive whose build imports torch: built against the torch installed, without its
# optional CUDA extension, as the Makefile installs it.
SAM2_INSTALL = "SAM2_BUILD_CUDA=0 pip install --no-build-isolation sam2==1.1.0, the extra's torch installed first"
BACKEND_PACKAGES = {  # backend -> (module, pip extra, how to install it when not the extra alone)
    "sam": ("segment_anything", "sam", None),
    "sam_prompted": ("segment_anything", "sam", None),
    "sam2": ("sam2", "sam", SAM2_INSTALL),
}


def require_extra(module: str, extra: str, choice: str, install: str | None = None) -> None:
    """Raise a ConfigValueError naming `choice` and what to install (`install`, by default the pip
    extra) when `module`, which only an optional dependency set (pyproject.toml's `extra`)
    installs, cannot be imported."""
    try:
        importlib.import_module(module)
    except ImportError as error:
        install = install or f"pip install -e '.[{extra}]'"
        raise ConfigValueError(
            f"config value {choice}: needs the optional dependencies of binpick[{extra}], "
            f"not installed here ({error}): {install} (make test installs every extra)"
        ) from None


def require_backend_package(config: ProposalsConfig) -> None:
    """`require_extra` of a SAM backend's package (`BACKEND_PACKAGES`)."""
    module, extra, install = BACKEND_PACKAGES[config.backend]
    require_extra(module, extra, f"proposals.backend={config.backend}", install)


def build_proposer(config: ProposalsConfig) -> Propose:
    """The `propose` function of the configured backend.

    The SAM backends import torch and load the checkpoint only when chosen; without their
    package installed they raise a ConfigValueError that says what to install.
    """
    if isinstance(config, GeometricConfig):
        from binpick.proposals.geometric import GeometricProposer

        return GeometricProposer(config).propose
    require_backend_package(config)
    if isinstance(config, Sam2Config):
        from binpick.proposals.sam2 import Sam2AutomaticProposer

        return Sam2AutomaticProposer.from_config(config).propose
    from binpick.proposals.sam import SamAutomaticProposer, SamPromptedProposer

    proposer = SamAutomaticProposer if isinstance(config, SamConfig) else SamPromptedProposer
    return proposer.from_config(config).propose


def for_workers(config: ProposalsConfig) -> ProposalsConfig:
    """The backend's config as workers build it: a SAM checkpoint's path made absolute, since a
    worker on another Ray node does not run in the stage's folder (the path must then hold the
    same file on every node). The cache's proposer identity keeps the path as configured."""
    checkpoint = getattr(config, "checkpoint", None)
    return replace(config, checkpoint=str(Path(checkpoint).absolute())) if checkpoint else config


def make_executor(config: ExecutorConfig, proposals: ProposalsConfig) -> FrameExecutor:
    """The configured executor (`executor` config group) running the configured backend.

    Serial builds the proposer here and now (a bad checkpoint stops the stage before any
    frame); the others build it once in each worker. On Ray the SAM backends run on model
    actors, the geometric backend on plain tasks.
    """
    if isinstance(config, SerialExecutorConfig):
        return SerialExecutor(build_proposer(proposals))
    if not isinstance(proposals, GeometricConfig):  # the workers build the proposer: say it here, once
        require_backend_package(proposals)
    make_proposer = partial(build_proposer, for_workers(proposals))
    if isinstance(config, ProcessesExecutorConfig):
        return ProcessExecutor(config.workers or available_cores(), make_proposer)
    require_extra("ray", "ray", "executor.kind=ray")
    if (config.address or "").startswith("ray://"):
        try:
            importlib.import_module("grpc")  # what Ray's client connects through
        except ImportError:
            raise ConfigValueError(
                f"config value executor.address: {config.address} connects through Ray's client, not installed "
                f"here (binpick[ray] installs Ray without it): pip install 'ray[client]', or run the stage on a "
                f"node of the cluster with executor.address=auto"
            ) from None
    return RayExecutor(config, make_proposer, model_actors=not isinstance(proposals, GeometricConfig))


@dataclass
class ProposalRun:
    """What a run over a dataset did: frame ids per outcome, names of removed temporary files."""

    computed: list[str] = field(default_factory=list)  # proposed in this run
    reused: list[str] = field(default_factory=list)  # cache file valid for this frame content and proposer
    restored: list[str] = field(default_factory=list)  # cache file moved back from the set-aside folder
    corrupt: list[str] = field(default_factory=list)  # cache file corrupt: set aside, then restored or computed
    outdated: list[str] = field(default_factory=list)  # cache file of other frame content or proposer: set aside
    stale: list[str] = field(default_factory=list)  # no longer in the dataset: cache file set aside
    failed: dict[str, str] = field(default_factory=dict)  # proposer raised or its worker was lost: the error; no file
    removed_temporaries: list[str] = field(default_factory=list)  # left by failed writes of an earlier run
    seconds: dict[str, float] = field(default_factory=dict)  # proposer wall time per computed frame

    def in_dataset_order(self, frames_ids: list[str]) -> None:
        """Computed and failed frames in the dataset's order (executors give them as they complete)."""
        position = {frame_id: index for index, frame_id in enumerate(frames_ids)}
        self.computed.sort(key=position.__getitem__)
        self.seconds = {frame_id: self.seconds[frame_id] for frame_id in self.computed}
        self.failed = {frame_id: self.failed[frame_id] for frame_id in sorted(self.failed, key=position.__getitem__)}


class FramesFailed(RuntimeError):
    """Frames whose proposals failed: the run did every other frame, the stage fails so that DVC
    does not record an incomplete output, and a rerun proposes only the failed frames."""


def raise_if_failed(run: ProposalRun, cache_dir: Path) -> None:
    """Raises FramesFailed naming each failed frame's cache file and its error, when any failed."""
    if run.failed:
        frames = "; ".join(f"{cache_path(cache_dir, frame_id)}: {error}" for frame_id, error in run.failed.items())
        raise FramesFailed(
            f"{len(run.failed)} frames failed, their cache files not written ({frames}); the other "
            f"frames are cached: run the masks stage again to propose only these"
        )


def usable_set_aside_file(path: Path, frame_hash: str, proposer_hash: str, image_size: tuple[int, int]) -> bool:
    """Whether a set-aside cache file exists and is valid for this frame content and proposer
    (a corrupt one is logged and stays where it is)."""
    try:
        return load_cached(path, frame_hash, proposer_hash, image_size) is not None
    except CorruptCacheError as exc:
        logger.warning("%s; not restored", exc)
        return False


def reuse_cached(frame: Frame, frame_hash: str, cache_dir: Path, proposer_hash: str, run: ProposalRun) -> bool:
    """Whether the frame's cache file, or its file of this content and proposer in the set-aside
    folder (moved back), holds its proposals. A cache file that cannot be used is set aside;
    each outcome is recorded in `run`."""
    path = cache_path(cache_dir, frame.frame_id)
    set_aside_dir = set_aside_proposals_dir(cache_dir)
    try:
        cached = load_cached(path, frame_hash, proposer_hash, frame.shape)
    except CorruptCacheError as exc:
        logger.warning("%s; set aside", exc)
        set_aside(path, set_aside_dir, corrupt_set_aside_name(path))
        run.corrupt.append(frame.frame_id)
        cached = None
    if cached is not None:
        run.reused.append(frame.frame_id)
        return True
    if path.exists():  # made from other frame content or another proposer
        set_aside(path, set_aside_dir, stated_set_aside_name(path))
        run.outdated.append(frame.frame_id)
    kept = set_aside_dir / set_aside_name(frame.frame_id, frame_hash, proposer_hash)
    if usable_set_aside_file(kept, frame_hash, proposer_hash, frame.shape):
        os.replace(kept, path)
        run.restored.append(frame.frame_id)
        return True
    return False


def frames_to_propose(
    frames_ids: list[str],
    load_frame: Callable[[str], Frame],
    cache_dir: Path,
    proposer_hash: str,
    run: ProposalRun,
    frame_hashes: dict[str, str],
    progress: tqdm,
) -> Iterator[Frame]:
    """The frames that neither the cache nor its set-aside folder holds, loaded one by one as
    an executor pulls them (their content hashes kept in `frame_hashes`), as proposers see them
    (`proposer_input`); the frames found cached count on `progress` as they pass."""
    for frame_id in frames_ids:
        frame = load_frame(frame_id)
        frame_hash = frame_content_hash(frame)
        if reuse_cached(frame, frame_hash, cache_dir, proposer_hash, run):
            progress.update()
            continue
        frame_hashes[frame_id] = frame_hash
        yield proposer_input(frame)


def store_result(
    result: FrameResult, cache_dir: Path, frame_hash: str, proposer_hash: str, proposer_key: dict, run: ProposalRun
) -> None:
    """Write a frame's cache file as its result arrives, or log and count its failure (no file)."""
    path = cache_path(cache_dir, result.frame_id)
    if result.error is not None:
        logger.error("%s: not written, proposing frame %s failed: %s", path, result.frame_id, result.error)
        run.failed[result.frame_id] = result.error
        return
    write_cached(path, result.frame_id, frame_hash, proposer_hash, proposer_key, result.records)
    run.computed.append(result.frame_id)
    run.seconds[result.frame_id] = result.seconds


def set_aside_frames_not_in_dataset(
    frames_ids: list[str], cache_dir: Path, set_aside_dir: Path, run: ProposalRun
) -> None:
    """Move the cache files of frames not in `frames_ids` to the set-aside folder; counted in `run.stale`."""
    wanted = {cache_path(cache_dir, f).name for f in frames_ids}
    for stale in sorted(cache_dir.glob("*.json")):
        if stale.name not in wanted:
            set_aside(stale, set_aside_dir, stated_set_aside_name(stale))
            run.stale.append(stale.stem)


def propose_dataset(
    frames_ids: list[str],
    load_frame: Callable[[str], Frame],
    propose: Propose | FrameExecutor,
    proposer_key: dict,
    cache_dir: Path,
) -> ProposalRun:
    """Proposals of every frame, computed only where neither the cache folder nor its
    set-aside folder holds them for this content and config.

    `propose` is a proposer run here, frame after frame, or an executor (`make_executor`)
    that runs it elsewhere: the frames to propose stream to it and each frame's cache file is
    written as its result comes back, so the files, and the records in them, are the same
    whichever ran them. A frame whose proposer raised or whose worker was lost gets no file
    and is counted in `failed` (with its error, logged naming the file); the run goes on.

    `proposer_key` identifies the proposer (see `proposer_identity`); it is hashed and
    stored with every frame's records. Temporary files left by failed writes of an earlier
    run are removed first. No cache file is deleted: one that is corrupt (logged), made from
    other frame content or another proposer, or of a frame no longer in the dataset is
    moved to the set-aside folder (`set_aside_proposals_dir`) under a name keyed by its
    content; a frame whose cache file is missing or unusable gets its file of this content
    and proposer back from there if it is kept, and is proposed otherwise. The cache folder
    so holds exactly the dataset's frames (less the failed ones).
    """
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    set_aside_dir = set_aside_proposals_dir(cache_dir)
    proposer_hash = config_hash(proposer_key)
    executor = propose if isinstance(propose, FrameExecutor) else SerialExecutor(propose)
    run = ProposalRun(removed_temporaries=remove_leftover_temporaries(cache_dir))
    if run.removed_temporaries:
        logger.warning(
            "%s: removed %d leftover temporary files of writes that failed in an earlier run",
            cache_dir,
            len(run.removed_temporaries),
        )
    frame_hashes: dict[str, str] = {}
    with tqdm(total=len(frames_ids), desc="proposals", unit="frame") as progress:
        to_propose = frames_to_propose(frames_ids, load_frame, cache_dir, proposer_hash, run, frame_hashes, progress)
        for result in executor.run(to_propose):
            store_result(result, cache_dir, frame_hashes.pop(result.frame_id), proposer_hash, proposer_key, run)
            progress.update()
    run.in_dataset_order(frames_ids)
    set_aside_frames_not_in_dataset(frames_ids, cache_dir, set_aside_dir, run)
    logger.info(
        "proposals in %s: %d computed, %d reused from cache, %d restored from %s, %d failed; set aside "
        "there: %d of other frame content or proposer, %d corrupt, %d no longer in the dataset",
        cache_dir,
        len(run.computed),
        len(run.reused),
        len(run.restored),
        set_aside_dir,
        len(run.failed),
        len(run.outdated),
        len(run.corrupt),
        len(run.stale),
    )
    return run
