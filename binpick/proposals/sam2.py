"""The SAM 2 proposal backend `sam2`: SAM 2's own `SAM2AutomaticMaskGenerator` over the whole RGB image.

The model is built from a model config the `sam2` package ships (`proposals.model_cfg`, e.g.
`configs/sam2.1/sam2.1_hiera_t.yaml`), composed by Hydra as `sam2.build_sam.build_sam2` composes
it, with `proposals.hydra_overrides_extra`, then given the weights of the local file
`proposals.checkpoint` in the official format (a torch file whose "model" key holds the state
dict). The records are the SAM backend's (`generator_records`). A checkpoint is never
downloaded: every failure to build the model is one `Sam2CheckpointError` that says what is
wrong and where the official checkpoints are.

Importing `sam2` initialises Hydra's global state with the package's configs; the model config is
composed with that state set aside (`hydra_set_aside`), so the project's own compositions of
`conf/` and this one never see each other's.
"""

import logging
from collections.abc import Mapping
from dataclasses import asdict
from functools import partial

from hydra import initialize_config_module
from hydra.errors import HydraException
from omegaconf.errors import OmegaConfBaseException
from sam2.automatic_mask_generator import SAM2AutomaticMaskGenerator
from sam2.build_sam import build_sam2
from sam2.modeling.sam2_base import SAM2Base

from binpick.core.compose import hydra_set_aside
from binpick.core.config import Sam2Config, Sam2GeneratorConfig
from binpick.core.frame import Frame
from binpick.proposals.records import MaskRecord
from binpick.proposals.sam_shared import brief, configured_path, generator_records, read_checkpoint, resolve_device

logger = logging.getLogger(__name__)

SAM2_CHECKPOINT_URL = "https://github.com/facebookresearch/sam2#download-checkpoints"
OFFICIAL_CHECKPOINTS = {  # model_cfg of SAM 2.1 -> file name of Meta's release
    "configs/sam2.1/sam2.1_hiera_t.yaml": "sam2.1_hiera_tiny.pt",
    "configs/sam2.1/sam2.1_hiera_s.yaml": "sam2.1_hiera_small.pt",
    "configs/sam2.1/sam2.1_hiera_b+.yaml": "sam2.1_hiera_base_plus.pt",
    "configs/sam2.1/sam2.1_hiera_l.yaml": "sam2.1_hiera_large.pt",
}
SAM2_PACKAGE = "sam2"  # the package whose configs/ Hydra composes model_cfg from
SAM2_HYDRA_VERSION = "1.2"  # the version_base sam2/__init__.py initialises Hydra with


class Sam2CheckpointError(RuntimeError):
    """A SAM 2 model cannot be built from the configured model_cfg and checkpoint."""


def _checkpoint_error(problem: str, checkpoint: str | None, model_cfg: str) -> Sam2CheckpointError:
    example_cfg = model_cfg if model_cfg in OFFICIAL_CHECKPOINTS else next(iter(OFFICIAL_CHECKPOINTS))
    return Sam2CheckpointError(
        f"SAM 2 checkpoint problem: {problem} (config key proposals.checkpoint = {configured_path(checkpoint)}, "
        f"proposals.model_cfg = {model_cfg!r}). SAM 2's official checkpoints are published at "
        f"{SAM2_CHECKPOINT_URL} (e.g. {OFFICIAL_CHECKPOINTS[example_cfg]} for {example_cfg}); download the one "
        f"for your model_cfg and set proposals.checkpoint to its path: nothing is downloaded at run time."
    )


def build_random_sam2(model_cfg: str, hydra_overrides_extra: list[str], device: str = "cpu") -> SAM2Base:
    """SAM 2 of the sam2 package's config `model_cfg` with `hydra_overrides_extra`, randomly
    initialised (torch's generator), in eval mode on `device`: `build_sam2` without a checkpoint."""
    with hydra_set_aside(), initialize_config_module(SAM2_PACKAGE, version_base=SAM2_HYDRA_VERSION):
        return build_sam2(model_cfg, None, device=device, hydra_overrides_extra=list(hydra_overrides_extra))


def load_sam2(model_cfg: str, checkpoint: str | None, hydra_overrides_extra: list[str], device: str) -> SAM2Base:
    """SAM 2 of `model_cfg` with the weights of the local file `checkpoint`, in eval mode on `device`.

    The model is built without weights and the state dict loaded here, so that every failure
    is one `Sam2CheckpointError`: no checkpoint set, no such file, an unreadable or corrupt
    file, a file without the official "model" state dict, a model config the package lacks
    or cannot compose, or a file of another model.
    """
    fail = partial(_checkpoint_error, checkpoint=checkpoint, model_cfg=model_cfg)
    state = read_checkpoint(checkpoint, fail)
    weights = state.get("model")
    if not isinstance(weights, Mapping):
        raise fail('the file has no "model" state dict, so it is not a SAM 2 checkpoint (a SAM one holds no "model")')
    try:
        model = build_random_sam2(model_cfg, hydra_overrides_extra)
    except (HydraException, OmegaConfBaseException) as error:
        raise fail(
            f"model_cfg with proposals.hydra_overrides_extra {list(hydra_overrides_extra)} cannot be composed from "
            f"the sam2 package's configs, e.g. {next(iter(OFFICIAL_CHECKPOINTS))} ({brief(error)})"
        ) from error
    try:
        model.load_state_dict(weights)
    except RuntimeError as error:
        raise fail(f"the file does not match model_cfg {model_cfg!r} ({brief(error)})") from error
    logger.info("loaded SAM 2 %s from %s", model_cfg, checkpoint)
    return model.to(resolve_device(device)).eval()


class Sam2AutomaticProposer:
    """Masks of `SAM2AutomaticMaskGenerator` over the whole RGB image, as `generator_records`
    (the SAM backend's records: COCO RLE, SAM 2's predicted IoU and stability; empty masks dropped)."""

    backend = "sam2"

    def __init__(self, model: SAM2Base, generator: Sam2GeneratorConfig) -> None:
        self.generator = SAM2AutomaticMaskGenerator(model, **asdict(generator), output_mode="coco_rle")

    @classmethod
    def from_config(cls, cfg: Sam2Config) -> "Sam2AutomaticProposer":
        return cls(load_sam2(cfg.model_cfg, cfg.checkpoint, cfg.hydra_overrides_extra, cfg.device), cfg.generator)

    def propose(self, frame: Frame) -> list[MaskRecord]:
        """Records of the frame's RGB image (H, W, 3) uint8; masks of size (H, W)."""
        records = generator_records(self.generator.generate(frame.rgb), self.backend)
        logger.debug("frame %s: %d SAM 2 masks", frame.frame_id, len(records))
        return records
