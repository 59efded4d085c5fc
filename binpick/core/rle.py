"""COCO run-length encoding of boolean masks (pycocotools), the form every mask is stored and compared in."""

import numpy as np
from pycocotools import mask as mask_utils


def encode_mask(mask: np.ndarray) -> dict:
    """COCO RLE of a boolean mask (H, W), with `counts` as str (JSON-ready)."""
    rle = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
    rle["counts"] = rle["counts"].decode("ascii")
    return rle


def encode_boxed_mask(crop: np.ndarray, top_left: tuple[int, int], image_size: tuple[int, int]) -> dict:
    """`encode_mask` of the mask (H, W) = `image_size` that is `crop` (h, w) bool from pixel
    `top_left` (row, column) on and False elsewhere, in the time of the crop's columns.

    The runs are counted as `pycocotools.mask.encode` counts them (Fortran order, from a
    run of False, every run but that first one non-empty) in the crop's columns at full
    height, then compressed by pycocotools.
    """
    (top, left), (h, w) = top_left, image_size
    padded = np.zeros(crop.shape[1] * h + 2, dtype=np.int8)  # False before and after: every run of True has two bounds
    columns = padded[1:-1].reshape(crop.shape[1], h)  # (w, H): the mask's columns left.. in Fortran order
    columns[:, top:top + crop.shape[0]] = crop.T
    bounds = np.flatnonzero(padded[1:] != padded[:-1]) + left * h  # Fortran-order index of each run's start
    counts = np.diff(np.concatenate([[0], bounds, [h * w]]))
    if counts[-1] == 0:  # the mask holds the image's last pixel: no run of False after it
        counts = counts[:-1]
    rle = mask_utils.frPyObjects({"size": [h, w], "counts": counts}, h, w)
    rle["counts"] = rle["counts"].decode("ascii")
    return rle
