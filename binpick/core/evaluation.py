"""Mask metrics against ground truth (the thesis's evaluation protocol).

IoU, precision `TP/(TP+FP)`, recall `TP/(TP+FN)` and F1 of a predicted mask against a
ground-truth instance, computed on COCO RLEs with pycocotools.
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


def pair_metrics(predicted: list[dict], predicted_area_px: np.ndarray, ground_truth: list[dict],
                 ground_truth_area_px: np.ndarray) -> PairMetrics:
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


def instance_rles(instances: tuple[Instance, ...]) -> list[dict]:
    return [encode_mask(instance.mask) for instance in instances]
