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

import math
from typing import TypedDict

import cv2
import numpy as np
from pycocotools import mask as mask_utils

from binpick.core.config import PROPOSAL_BACKENDS
from binpick.core.rle import decode_window, encode_boxed_mask, encode_mask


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


def upsampled_record(record: MaskRecord, image_size: tuple[int, int]) -> MaskRecord:
    """`record`, of a mask (h, w), for the same view at `image_size` (H, W), each side at least as
    large: the mask resampled bilinearly (a pixel is in it where the interpolated mask is at least
    one half, as SAM upsamples its low-resolution masks), in its box widened by a pixel; the
    point and crop box scaled (pixel centres map onto pixel centres); the scores kept."""
    (h, w), (height, width) = record["segmentation"]["size"], image_size
    sx, sy = width / w, height / h
    x, y, box_w, box_h = (int(v) for v in record["bbox"])
    left, top, right, bottom = max(x - 1, 0), max(y - 1, 0), min(x + box_w + 2, w), min(y + box_h + 2, h)
    big_left, big_top = max(math.floor((left + 0.5) * sx - 0.5), 0), max(math.floor((top + 0.5) * sy - 0.5), 0)
    big_right = min(math.ceil((right - 0.5) * sx - 0.5) + 1, width)
    big_bottom = min(math.ceil((bottom - 0.5) * sy - 0.5) + 1, height)
    to_small = np.array(  # a pixel of the big box -> its point in the small box
        [[1 / sx, 0.0, (big_left + 0.5) / sx - 0.5 - left], [0.0, 1 / sy, (big_top + 0.5) / sy - 0.5 - top]]
    )
    crop = decode_window(record["segmentation"], slice(top, bottom), slice(left, right)) * np.uint8(255)
    size = (big_right - big_left, big_bottom - big_top)
    big = cv2.warpAffine(
        crop, to_small, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE
    )
    big = big >= 128
    x0, y0, crop_w, crop_h = record["crop_box"]
    return make_boxed_record(
        big,
        (big_top, big_left),
        image_size,
        record["predicted_iou"],
        record["stability_score"],
        [[(px + 0.5) * sx - 0.5, (py + 0.5) * sy - 0.5] for px, py in record["point_coords"]],
        [x0 * sx, y0 * sy, crop_w * sx, crop_h * sy],
        record["backend"],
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
