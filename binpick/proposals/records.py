"""The one mask record schema shared by every proposal backend.

It is the record of SAM's `SamAutomaticMaskGenerator(output_mode="coco_rle")`, plus the
name of the backend that made it:

- `segmentation`: COCO RLE `{"size": [H, W], "counts": str}` (pycocotools, Fortran order);
- `area`: mask pixels; `bbox`: `[x, y, w, h]` pixels (XYWH) of the mask's extent;
- `predicted_iou`, `stability_score`: confidence in [0, 1] (meaning per backend, see its docs);
- `point_coords`: `[[x, y], ...]` pixels, the prompt(s) or seed point(s) of the mask;
- `crop_box`: `[x, y, w, h]` pixels of the image crop the mask was found in;
- `backend`: "geometric", "sam", "sam_prompted" or "sam2".
"""

from typing import TypedDict

import cv2
import numpy as np
from pycocotools import mask as mask_utils

from binpick.core.config import PROPOSAL_BACKENDS
from binpick.core.rle import encode_boxed_mask, encode_mask


class MaskRecord(TypedDict):
    segmentation: dict
    area: int
    bbox: list[float]
    predicted_iou: float
    stability_score: float
    point_coords: list[list[float]]
    crop_box: list[float]
    backend: str


RECORD_KEYS = tuple(MaskRecord.__annotations__)


def decode_mask(record: MaskRecord) -> np.ndarray:
    """The boolean mask (H, W) of a record."""
    return mask_utils.decode(record["segmentation"]).astype(bool)


def mask_bbox_xywh(mask: np.ndarray) -> list[float]:
    """`[x, y, w, h]` pixels of the mask's extent (SAM's convention: w = x_max - x_min); zeros if empty."""
    if not mask.any():
        return [0.0, 0.0, 0.0, 0.0]
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(mask, dtype=np.uint8))
    return [float(x), float(y), float(w - 1), float(h - 1)]


def make_record(
    mask: np.ndarray,
    predicted_iou: float,
    stability_score: float,
    point_coords: list[list[float]],
    crop_box: list[float],
    backend: str,
) -> MaskRecord:
    """A record from a boolean mask (H, W) and its scores."""
    return MaskRecord(
        segmentation=encode_mask(mask),
        area=int(mask.sum()),
        bbox=mask_bbox_xywh(mask),
        predicted_iou=float(predicted_iou),
        stability_score=float(stability_score),
        point_coords=[[float(x), float(y)] for x, y in point_coords],
        crop_box=[float(v) for v in crop_box],
        backend=backend,
    )


def make_boxed_record(
    crop: np.ndarray,
    top_left: tuple[int, int],
    image_size: tuple[int, int],
    predicted_iou: float,
    stability_score: float,
    point_coords: list[list[float]],
    crop_box: list[float],
    backend: str,
) -> MaskRecord:
    """`make_record` of the mask (H, W) = `image_size` that is `crop` (h, w) bool from pixel
    `top_left` (row, column) on and False elsewhere, computed in the crop; `crop` must hold a
    True pixel."""
    x, y, width, height = mask_bbox_xywh(crop)
    return MaskRecord(
        segmentation=encode_boxed_mask(crop, top_left, image_size),
        area=int(np.count_nonzero(crop)),
        bbox=[float(x + top_left[1]), float(y + top_left[0]), width, height],
        predicted_iou=float(predicted_iou),
        stability_score=float(stability_score),
        point_coords=[[float(x), float(y)] for x, y in point_coords],
        crop_box=[float(v) for v in crop_box],
        backend=backend,
    )


def validate_record(record: dict, image_size: tuple[int, int]) -> None:
    """Raise ValueError naming the problem when `record` does not follow the schema.

    `image_size` is (H, W) of the frame the record belongs to.
    """
    missing = [k for k in RECORD_KEYS if k not in record]
    if missing:
        raise ValueError(f"mask record lacks key(s) {missing}")
    segmentation = record["segmentation"]
    if not isinstance(segmentation, dict) or not isinstance(segmentation.get("counts"), str):
        raise ValueError("segmentation is not a COCO RLE with string counts")
    if list(segmentation.get("size", [])) != list(image_size):
        raise ValueError(f"segmentation size {segmentation.get('size')} is not the frame's {list(image_size)}")
    if record["backend"] not in PROPOSAL_BACKENDS:
        raise ValueError(f"unknown backend {record['backend']!r}")
    for key in ("predicted_iou", "stability_score"):
        if not isinstance(record[key], (int, float)) or not np.isfinite(record[key]):
            raise ValueError(f"{key} is not a finite number: {record[key]!r}")
    if len(record["bbox"]) != 4 or len(record["crop_box"]) != 4:
        raise ValueError("bbox and crop_box must be [x, y, w, h]")
    points = record["point_coords"]
    if not isinstance(points, list) or not all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) for v in p) for p in points
    ):
        raise ValueError(f"point_coords is not a list of [x, y] numbers: {points!r}")
    h, w = image_size
    xy = np.array(points, dtype=np.float64).reshape(-1, 2)
    if not (np.isfinite(xy).all() and (xy >= 0).all() and (xy[:, 0] <= w).all() and (xy[:, 1] <= h).all()):
        raise ValueError(f"point_coords lie outside the {w}x{h} frame or are not finite: {record['point_coords']!r}")
    if int(record["area"]) != int(mask_utils.area(segmentation)):
        raise ValueError(f"area {record['area']} does not match the mask's {int(mask_utils.area(segmentation))} pixels")
