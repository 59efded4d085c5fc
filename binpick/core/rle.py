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
    columns[:, top : top + crop.shape[0]] = crop.T
    bounds = np.flatnonzero(padded[1:] != padded[:-1]) + left * h  # Fortran-order index of each run's start
    counts = np.diff(np.concatenate([[0], bounds, [h * w]]))
    if counts[-1] == 0:  # the mask holds the image's last pixel: no run of False after it
        counts = counts[:-1]
    rle = mask_utils.frPyObjects({"size": [h, w], "counts": counts}, h, w)
    rle["counts"] = rle["counts"].decode("ascii")
    return rle


def rle_counts(rle: dict) -> np.ndarray:
    """The run lengths (int64, from a run of False, Fortran order) of a compressed COCO RLE.

    The inverse of pycocotools' string compression (`rleToString` in its maskApi.c): each
    count is a little-endian run of 5-bit groups in characters from 48 on, bit 0x20 set on
    every character but a count's last, bit 0x10 of the last the sign; from the fourth count
    on, each is stored as its difference to the count two before it.
    """
    codes = (
        np.frombuffer(
            rle["counts"].encode("ascii") if isinstance(rle["counts"], str) else rle["counts"], dtype=np.uint8
        ).astype(np.int64)
        - 48
    )
    if not codes.size:
        return np.zeros(0, dtype=np.int64)
    last = (codes & 0x20) == 0  # the last character of each count
    count_of = np.concatenate([[0], np.cumsum(last)[:-1]])  # which count each character belongs to
    starts = np.flatnonzero(np.concatenate([[True], last[:-1]]))
    shift = 5 * (np.arange(codes.size) - starts[count_of])
    values = np.bincount(count_of, weights=(codes & 0x1F) << shift).astype(np.int64)
    ends = np.flatnonzero(last)
    negative = (codes[ends] & 0x10) != 0
    values[negative] -= 1 << (shift[ends[negative]] + 5)
    counts = values.copy()  # from the fourth count on, each is stored as its difference to the count two before
    counts[1::2] = np.cumsum(values[1::2])
    counts[2::2] = np.cumsum(values[2::2])
    return counts


def decode_window(rle: dict, rows: slice, columns: slice) -> np.ndarray:
    """`pycocotools.mask.decode(rle)[rows, columns]` as C-contiguous uint8 0/1, without decoding
    the rest of the image: only the runs in the window's columns are expanded. `rows` and
    `columns` are slices with start and stop inside the image, step 1."""
    height = rle["size"][0]
    counts = rle_counts(rle)
    first, last = columns.start * height, columns.stop * height  # the window's columns, Fortran order
    bounds = np.concatenate([[0], np.cumsum(counts)])
    runs = np.clip(bounds, first, last)
    lengths = np.diff(runs)
    values = np.arange(len(counts), dtype=np.int64) % 2  # runs alternate False, True
    flat = np.repeat(values.astype(np.uint8), lengths)
    return np.ascontiguousarray(flat.reshape(columns.stop - columns.start, height).T[rows])
