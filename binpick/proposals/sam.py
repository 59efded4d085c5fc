"""The two Segment Anything (SAM) proposal backends: `sam` and `sam_prompted`.

- `sam` (`SamAutomaticProposer`): SAM's own `SamAutomaticMaskGenerator` over the whole RGB
  image, a grid of point prompts (32 x 32 = 1024 by default), exactly as the thesis ran it.
- `sam_prompted` (`SamPromptedProposer`): SAM prompted with boxes and points derived from
  the depth map (see `depth_regions`), one image embedding per frame and a few hundred
  prompts at most, then the same confidence filters and box NMS as the generator.

Both return records of the shared schema (`binpick.proposals.records`). A SAM checkpoint is never
downloaded: `load_sam` reads the file named by `proposals.checkpoint` and fails with one
`SamCheckpointError` that says what is wrong and where the official checkpoints are.
"""

import logging
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from functools import partial

import cv2
import numpy as np
import torch
from segment_anything import SamAutomaticMaskGenerator, SamPredictor, sam_model_registry
from segment_anything.modeling import Sam
from segment_anything.utils.amg import (
    MaskData,
    batch_iterator,
    batched_mask_to_box,
    calculate_stability_score,
    mask_to_rle_pytorch,
    rle_to_mask,
)
from torchvision.ops import batched_nms

from binpick.core.config import DepthPromptConfig, MaskFilterConfig, SamConfig, SamGeneratorConfig, SamPromptedConfig
from binpick.core.depth import inpaint_missing_depth
from binpick.core.frame import Frame
from binpick.proposals.records import MaskRecord, make_record
from binpick.proposals.sam_shared import brief, configured_path, generator_records, read_checkpoint, resolve_device

logger = logging.getLogger(__name__)

SAM_CHECKPOINT_URL = "https://github.com/facebookresearch/segment-anything#model-checkpoints"
OFFICIAL_CHECKPOINTS = {  # model_type -> file name of Meta's release
    "vit_b": "sam_vit_b_01ec64.pth",
    "vit_l": "sam_vit_l_0b3195.pth",
    "vit_h": "sam_vit_h_4b8939.pth",
    "default": "sam_vit_h_4b8939.pth",  # segment_anything's "default" is ViT-H
}
ENCODER_DIM_MODEL_TYPES = {768: "vit_b", 1024: "vit_l", 1280: "vit_h"}  # rows of patch_embed.proj.weight
ENCODER_DIM_KEY = "image_encoder.patch_embed.proj.weight"


# --- loading a SAM model --------------------------------------------------------------


class SamCheckpointError(RuntimeError):
    """A SAM model cannot be built from the configured model_type and checkpoint."""


def _checkpoint_error(problem: str, checkpoint: str | None, model_type: str) -> SamCheckpointError:
    example = OFFICIAL_CHECKPOINTS.get(model_type, OFFICIAL_CHECKPOINTS["vit_b"])
    example_type = model_type if model_type in OFFICIAL_CHECKPOINTS else "vit_b"
    return SamCheckpointError(
        f"SAM checkpoint problem: {problem} (config key proposals.checkpoint = {configured_path(checkpoint)}, "
        f"proposals.model_type = {model_type!r}). SAM's official checkpoints are published at "
        f"{SAM_CHECKPOINT_URL} (e.g. {example} for {example_type}); download the one for your "
        f"model_type and set proposals.checkpoint to its path: nothing is downloaded at run time."
    )


def _canonical_model_type(model_type: str) -> str:
    return "vit_h" if model_type == "default" else model_type


def _mismatch_problem(state: Mapping, model_type: str, error: RuntimeError) -> str:
    """Why a loaded state dict does not fit `model_type`, naming the type it seems to be for."""
    weight = state.get(ENCODER_DIM_KEY)
    if not isinstance(weight, torch.Tensor):
        return (
            f"the file does not match model_type {model_type!r}: it has no {ENCODER_DIM_KEY}, "
            f"so it does not look like a SAM checkpoint ({brief(error)})"
        )
    dim = int(weight.shape[0])
    guess = ENCODER_DIM_MODEL_TYPES.get(dim)
    known = ", ".join(f"{d} {t}" for d, t in ENCODER_DIM_MODEL_TYPES.items())
    if guess is None:
        return (
            f"the file does not match model_type {model_type!r}: its image encoder embedding dim is "
            f"{dim}, which is none of SAM's ({known})"
        )
    if guess != _canonical_model_type(model_type):
        return (
            f"the file does not match model_type {model_type!r}: it seems to be a {guess!r} checkpoint "
            f"(image encoder embedding dim {dim}); set proposals.model_type={guess}"
        )
    return f"the file does not match model_type {model_type!r} ({brief(error)})"


def load_sam(model_type: str, checkpoint: str | None, device: str = "auto") -> Sam:
    """SAM `model_type` with the weights of the local file `checkpoint`, in eval mode on `device`.

    The model is built without weights and the state dict loaded here (torch.load with
    weights_only=True), so that every failure is one `SamCheckpointError`: unknown
    model_type, no checkpoint set, no such file, unreadable/corrupt file, or a file of
    another model.
    """
    fail = partial(_checkpoint_error, checkpoint=checkpoint, model_type=model_type)
    if model_type not in sam_model_registry:
        raise fail(
            f"unknown model_type {model_type!r} (config key proposals.model_type); "
            f"valid ones are {sorted(sam_model_registry)}"
        )
    state = read_checkpoint(checkpoint, fail)
    sam = sam_model_registry[model_type](checkpoint=None)
    try:
        sam.load_state_dict(state)
    except RuntimeError as error:
        raise fail(_mismatch_problem(state, model_type, error)) from error
    logger.info("loaded SAM %s from %s", model_type, checkpoint)
    return sam.to(resolve_device(device)).eval()


# --- backend "sam": SAM's automatic mask generator -------------------------------------


class SamAutomaticProposer:
    """Masks of `SamAutomaticMaskGenerator` over the whole RGB image (the thesis's proposals),
    as `generator_records` (empty masks dropped)."""

    backend = "sam"

    def __init__(self, model: Sam, generator: SamGeneratorConfig) -> None:
        self.generator = SamAutomaticMaskGenerator(model, **asdict(generator), output_mode="coco_rle")

    @classmethod
    def from_config(cls, cfg: SamConfig) -> "SamAutomaticProposer":
        return cls(load_sam(cfg.model_type, cfg.checkpoint, cfg.device), cfg.generator)

    def propose(self, frame: Frame) -> list[MaskRecord]:
        """Records of the frame's RGB image (H, W, 3) uint8; masks of size (H, W)."""
        records = generator_records(self.generator.generate(frame.rgb), self.backend)
        logger.debug("frame %s: %d SAM masks", frame.frame_id, len(records))
        return records


# --- backend "sam_prompted": prompts from depth ----------------------------------------


@dataclass(frozen=True)
class DepthRegions:
    """Prompt regions of one depth map, largest first (N regions)."""

    boxes_xyxy: np.ndarray  # (N, 4) float32 px, [x_min, y_min, x_max, y_max] of the region's pixels
    points_xy: np.ndarray  # (N, 2) float32 px, [x, y] of the region pixel farthest from its boundary
    areas: np.ndarray  # (N,) int64 px

    def __len__(self) -> int:
        return len(self.areas)


def depth_discontinuities(depth_m: np.ndarray, jump_rel: float, window_px: int) -> np.ndarray:
    """(H, W) bool: pixels with a pixel within `window_px` (square window) nearer by > `jump_rel` * their depth.

    `depth_m` (H, W) metres, no missing pixel. Only the far side of a depth step is marked
    (a band of about `window_px` pixels), so the surface in front, the object on top, keeps
    all its pixels. The window lets a step that the sensor spreads over a few pixels count.
    """
    depth = depth_m.astype(np.float32)
    nearest = cv2.erode(depth, np.ones((2 * window_px + 1, 2 * window_px + 1), np.uint8))
    return depth - nearest > jump_rel * depth


@dataclass(frozen=True)
class _Component:
    """A connected set of pixels, stored inside its bounding box."""

    mask: np.ndarray  # (h, w) bool
    x0: int  # px, image column of mask[:, 0]
    y0: int  # px, image row of mask[0, :]

    @property
    def area(self) -> int:
        return int(self.mask.sum())

    @property
    def box_xyxy(self) -> tuple[int, int, int, int]:
        """[x_min, y_min, x_max, y_max] px of its pixels in the image."""
        h, w = self.mask.shape
        return self.x0, self.y0, self.x0 + w - 1, self.y0 + h - 1

    def innermost_point(self) -> tuple[int, int]:
        """(x, y) px in the image of its pixel farthest from its boundary (cv2.distanceTransform)."""
        distance = cv2.distanceTransform(np.pad(self.mask.astype(np.uint8), 1), cv2.DIST_L2, 5)[1:-1, 1:-1]
        y, x = np.unravel_index(int(np.argmax(distance)), distance.shape)
        return self.x0 + int(x), self.y0 + int(y)


def _components(mask: np.ndarray, min_area_px: int, x0: int = 0, y0: int = 0) -> list[_Component]:
    """4-connected components of `mask` (h, w) bool, whose (0, 0) is image pixel (x0, y0), of >= min_area_px."""
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=4)
    components = []
    for i in range(1, count):
        left, top, width, height, area = stats[i]
        if area >= min_area_px:
            crop = labels[top : top + height, left : left + width] == i
            components.append(_Component(crop, x0 + int(left), y0 + int(top)))
    return components


def _slab_clusters(region: _Component, depth_m: np.ndarray, cfg: DepthPromptConfig) -> list[_Component]:
    """Surface clusters of a region spanning several depth slabs; none if it lies in one slab.

    `depth_m` (H, W) metres of the whole image. Slab k holds depths in
    [d_min + k t, d_min + (k+1) t), t = slab_thickness_m, d_min the region's nearest depth.
    """
    h, w = region.mask.shape
    depth = depth_m[region.y0 : region.y0 + h, region.x0 : region.x0 + w]
    slabs = np.floor((depth - depth[region.mask].min()) / cfg.slab_thickness_m).astype(np.int64)
    region_slabs = np.unique(slabs[region.mask])
    if len(region_slabs) < 2:
        return []
    return [
        c
        for k in region_slabs
        for c in _components(region.mask & (slabs == k), cfg.min_region_area_px, region.x0, region.y0)
    ]


def _prompt_components(depth_m: np.ndarray, cfg: DepthPromptConfig) -> list[_Component]:
    """Regions between depth discontinuities and their slab clusters; `depth_m` (H, W) metres, none missing."""
    edges = depth_discontinuities(depth_m, cfg.depth_jump_rel, cfg.jump_window_px)
    regions = _components(~edges, cfg.min_region_area_px)
    return regions + [c for r in regions for c in _slab_clusters(r, depth_m, cfg)]


def depth_regions(depth_m: np.ndarray, cfg: DepthPromptConfig) -> DepthRegions:
    """The regions of a depth map (H, W) metres (NaN = missing) that SAM is prompted with.

    1. Missing depth is filled (`binpick.core.depth.inpaint_missing_depth`); a map with no depth at all gives
       no region (the frame gets no prompt, hence no record).
    2. Discontinuities: pixels behind a relative depth step larger than `depth_jump_rel`
       within `jump_window_px` (`depth_discontinuities`).
    3. Regions: 4-connected components of the other pixels, with >= `min_region_area_px`.
    4. Surface clusters: a region whose depth spans more than one slab of
       `slab_thickness_m` (counted from its nearest point) adds the connected components
       of each slab (>= `min_region_area_px`), e.g. the top of a pile whose sides slope
       too gently to count as a depth step.
    5. All are sorted by area, largest first, and the first `max_prompts // 2` kept; each
       gives a box prompt (its bounding box) and a point prompt (its pixel farthest from
       its boundary).
    """
    filled = inpaint_missing_depth(depth_m)
    components = _prompt_components(filled, cfg) if np.isfinite(filled).all() else []
    components = sorted(components, key=lambda c: -c.area)[: cfg.max_prompts // 2]
    return DepthRegions(
        boxes_xyxy=np.array([c.box_xyxy for c in components], dtype=np.float32).reshape(-1, 4),
        points_xy=np.array([c.innermost_point() for c in components], dtype=np.float32).reshape(-1, 2),
        areas=np.array([c.area for c in components], dtype=np.int64),
    )


class SamPromptedProposer:
    """SAM prompted with the boxes and points of `depth_regions`, one image embedding per frame.

    Each region gives a box prompt and a point prompt; each prompt gives 3 masks
    (multimask output), each a candidate with SAM's `predicted_iou` and a stability score
    computed as SAM's generator does (`calculate_stability_score` on the upsampled mask
    logits). Candidates are then filtered and de-duplicated exactly as
    `SamAutomaticMaskGenerator` does for one crop: predicted_iou > pred_iou_thresh,
    stability_score >= stability_score_thresh (a threshold of 0 disables its filter),
    box NMS scored by predicted_iou at box_nms_thresh; empty masks are dropped.
    A record's `point_coords` is its prompt point (the box centre for a box prompt) and
    its `crop_box` the whole image.
    """

    backend = "sam_prompted"

    def __init__(
        self, model: Sam, prompts: DepthPromptConfig, mask_filter: MaskFilterConfig, prompts_per_batch: int = 64
    ) -> None:
        self.predictor = SamPredictor(model)
        self.prompts = prompts
        self.mask_filter = mask_filter
        self.prompts_per_batch = prompts_per_batch

    @classmethod
    def from_config(cls, cfg: SamPromptedConfig) -> "SamPromptedProposer":
        return cls(
            load_sam(cfg.model_type, cfg.checkpoint, cfg.device), cfg.prompts, cfg.mask_filter, cfg.prompts_per_batch
        )

    def propose(self, frame: Frame) -> list[MaskRecord]:
        """Records of the frame (RGB (H, W, 3) uint8, depth (H, W) metres); masks of size (H, W)."""
        regions = depth_regions(frame.depth_m, self.prompts)
        if len(regions) == 0:
            logger.warning("frame %s: no depth region to prompt SAM with, no proposal", frame.frame_id)
            return []
        height, width = frame.shape
        self.predictor.set_image(frame.rgb)
        data = MaskData()
        box_centres = (regions.boxes_xyxy[:, :2] + regions.boxes_xyxy[:, 2:]) / 2
        for boxes, centres in batch_iterator(self.prompts_per_batch, regions.boxes_xyxy, box_centres):
            data.cat(self._decode(self._box_prompt(boxes), centres))
        for (points,) in batch_iterator(self.prompts_per_batch, regions.points_xy):
            data.cat(self._decode(self._point_prompt(points), points))
        self.predictor.reset_image()
        keep = batched_nms(
            data["boxes"].float(),
            data["iou_preds"],
            torch.zeros(len(data["boxes"]), device=data["boxes"].device),
            iou_threshold=self.mask_filter.box_nms_thresh,
        )
        data.filter(keep)
        data.to_numpy()
        records = [
            make_record(
                rle_to_mask(rle), float(iou), float(stability), [point.tolist()], [0, 0, width, height], self.backend
            )
            for rle, iou, stability, point in zip(
                data["rles"], data["iou_preds"], data["stability_score"], data["points"]
            )
        ]
        logger.debug(
            "frame %s: %d regions, %d prompts, %d masks kept",
            frame.frame_id,
            len(regions),
            2 * len(regions),
            len(records),
        )
        return records

    def _box_prompt(self, boxes_xyxy: np.ndarray) -> dict[str, torch.Tensor | None]:
        """predict_torch arguments for box prompts (B, 4) px of the original image."""
        boxes = self.predictor.transform.apply_boxes(boxes_xyxy, self.predictor.original_size)
        return {
            "point_coords": None,
            "point_labels": None,
            "boxes": torch.as_tensor(boxes, dtype=torch.float, device=self.predictor.device),
        }

    def _point_prompt(self, points_xy: np.ndarray) -> dict[str, torch.Tensor | None]:
        """predict_torch arguments for single foreground-point prompts (B, 2) px of the original image."""
        points = self.predictor.transform.apply_coords(points_xy, self.predictor.original_size)
        coords = torch.as_tensor(points, dtype=torch.float, device=self.predictor.device)[:, None, :]
        labels = torch.ones(coords.shape[:2], dtype=torch.int, device=self.predictor.device)
        return {"point_coords": coords, "point_labels": labels, "boxes": None}

    def _decode(self, prompt: dict[str, torch.Tensor | None], anchors_xy: np.ndarray) -> MaskData:
        """Filtered candidates of a batch of B prompts; `anchors_xy` (B, 2) px is each prompt's record point."""
        logits, iou_preds, _ = self.predictor.predict_torch(**prompt, multimask_output=True, return_logits=True)
        data = MaskData(
            masks=logits.flatten(0, 1),  # (3B, H, W) logits at the original image size
            iou_preds=iou_preds.flatten(0, 1),
            points=torch.as_tensor(anchors_xy).repeat_interleave(logits.shape[1], dim=0),
        )
        cfg = self.mask_filter
        if cfg.pred_iou_thresh > 0.0:
            data.filter(data["iou_preds"] > cfg.pred_iou_thresh)
        data["stability_score"] = calculate_stability_score(
            data["masks"], self.predictor.model.mask_threshold, cfg.stability_score_offset
        )
        if cfg.stability_score_thresh > 0.0:
            data.filter(data["stability_score"] >= cfg.stability_score_thresh)
        data["masks"] = data["masks"] > self.predictor.model.mask_threshold
        data.filter(data["masks"].flatten(1).any(dim=1))
        data["boxes"] = batched_mask_to_box(data["masks"])
        data["rles"] = mask_to_rle_pytorch(data["masks"])
        del data["masks"]
        return data
