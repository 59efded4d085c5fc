"""Mask metrics against ground truth (the thesis's evaluation protocol).

IoU, precision `TP/(TP+FP)`, recall `TP/(TP+FN)` and F1 of a predicted mask against a
ground-truth instance, computed on COCO RLEs with pycocotools. Where a frame's ground truth
labels only some pixels (`Frame.ground_truth_defined`), only those count.
"""

from dataclasses import dataclass

import numpy as np
from pycocotools import mask as mask_utils

from binpick.core.frame import Instance
from binpick.core.rle import encode_mask

PICKABLE_VISIBLE_FRACTION = 0.95  # pickable: nothing lies on the object, a robot can take it first
PICKABLE_MIN_IOU = 0.5  # pickable: the chosen mask is that object, not a part or a merge of it

METRICS = ("iou", "precision", "recall", "f1")  # of a mask against a ground-truth instance (PairMetrics)


@dataclass(frozen=True)
class PairMetrics:
    """Metrics of every (prediction, ground truth) pair, each an (N, G) array."""

    iou: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    f1: np.ndarray


def pair_metrics(
    predicted: list[dict], predicted_area_px: np.ndarray, ground_truth: list[dict], ground_truth_area_px: np.ndarray
) -> PairMetrics:
    """Metrics of N predicted against G ground-truth masks, given as COCO RLEs and their areas in pixels.

    (Areas are passed in: pycocotools 2.0.11's `area` fails on more than 255 RLEs.)
    """
    n, g = len(predicted), len(ground_truth)
    if n == 0 or g == 0:
        empty = np.zeros((n, g))
        return PairMetrics(empty, empty, empty, empty)
    iou = np.asarray(mask_utils.iou(predicted, ground_truth, [0] * g), dtype=np.float64).reshape(n, g)
    area_p = np.asarray(predicted_area_px, dtype=np.float64)[:, None]
    area_g = np.asarray(ground_truth_area_px, dtype=np.float64)[None, :]
    intersection = iou * (area_p + area_g) / (1.0 + iou)
    precision = np.divide(intersection, area_p, out=np.zeros_like(iou), where=area_p > 0)
    recall = np.divide(intersection, area_g, out=np.zeros_like(iou), where=area_g > 0)
    f1 = np.divide(2 * precision * recall, precision + recall, out=np.zeros_like(iou), where=precision + recall > 0)
    return PairMetrics(iou, precision, recall, f1)


def frame_pair_metrics(
    predicted: list[dict], predicted_area_px: np.ndarray, instances: tuple[Instance, ...], defined: np.ndarray | None
) -> PairMetrics:
    """Metrics of N predicted masks (COCO RLEs, areas in pixels) against a frame's G instances.

    With `defined` (H, W) bool (`Frame.ground_truth_defined`; the instances lie inside it),
    each prediction is first cut to the defined pixels, so that the pixels the ground truth
    does not label are neither true nor false positives (a void region).
    """
    if defined is not None and predicted:
        region = encode_mask(defined)
        predicted = [mask_utils.merge([rle, region], intersect=True) for rle in predicted]
        predicted_area_px = np.array([mask_utils.area(rle) for rle in predicted])
    return pair_metrics(
        predicted,
        predicted_area_px,
        [encode_mask(i.mask) for i in instances],
        np.array([i.mask.sum() for i in instances]),
    )
