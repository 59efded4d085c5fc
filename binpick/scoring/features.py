"""Per-mask terms of every cached proposal and their match to ground truth (the `features` stage).

One row per proposal (the thesis's per-mask terms; lower is better for every score):

- `depth_score`: median of the valid depth (finite, > 0) on the mask, metres; `depth_std_m`
  the standard deviation of the same values; `var_score = min(depth_std_m / 0.02, 1)`.
  A mask with no valid depth pixel takes its values from the frame's depth map filled by
  Navier-Stokes inpainting (`binpick.core.depth.inpaint_missing_depth`, computed at most once
  per frame and only when a mask needs it; `depth_inpainted` is True for such a mask).
  When the frame has no depth at all the filled map is all NaN too, and such a mask's
  `depth_score`, `depth_std_m` and `var_score` are NaN (the scorer treats it as no candidate).
- `area_norm = area_px / (H*W)` and three area penalties: `area_score_range` (thesis code,
  ideal range 2 %-5 %), `area_score_upper_limit` (penalise only above 15 %),
  `area_score_gt_relative` (`|a - a_gt| / a_gt`, `a_gt` the dataset's mean ground-truth
  area fraction; NaN when the dataset has no ground truth).
- `area_m2 = area_px * depth_score^2 / (fx * fy)`: the mask's area in the world at its median
  depth, square metres, free of the camera's distance, focal length and resolution (NaN
  without depth). The scorer compares it with the frame's typical object area
  (`typical_object_area_m2`, `metric_area_score`).
- `compactness` (Polsby-Popper) and `shape_score = 1 / (compactness + 1)`.
- `edge_dist_px` (from the record's bbox) and `border_penalty = 1 / (edge_dist_px + 1)`.
- `occlusion_score` and `separation_score` (beyond the thesis; `binpick.scoring.surroundings`):
  how much of the outline borders something nearer, and how little the mask stands out
  from its surroundings in depth, both in [0, 1], from the frame's own depth (not inpainted).
- `predicted_iou`, `stability_score` as proposed, `sam_iou_score = 1 - predicted_iou`,
  `sam_stability_score = 1 - stability_score`.
- Evaluation ("Evaluation protocol"): the ground-truth instance of highest IoU with the mask
  (`gt_instance_id`, `gt_visible_fraction`) and the mask's `iou`, `precision`, `recall`, `f1`
  against it, on the pixels the ground truth labels (`Frame.ground_truth_defined`). In a frame
  without ground truth the metrics are NaN; a mask that overlaps no instance (or a frame whose
  ground truth has no instance) gets metrics 0. In both cases `gt_instance_id` is -1 and `gt_visible_fraction` NaN.

Masks of zero area get no row (counted per frame). The Parquet file carries, as JSON
under the schema metadata key `b"binpick"`, every frame of the dataset (including those
without rows), the proposer and its hash, and `gt_mean_area_fraction` (None without ground truth).
"""

import json
import logging
import math
from collections.abc import Callable, Iterable
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from tqdm import tqdm

from binpick.core.config import Config
from binpick.core.depth import inpaint_missing_depth
from binpick.core.errors import DatasetError
from binpick.core.evaluation import METRICS, PICKABLE_VISIBLE_FRACTION, frame_pair_metrics
from binpick.core.files import write_atomically
from binpick.core.frame import Frame, Instance
from binpick.core.paths import features_path
from binpick.core.rle import decode_window
from binpick.proposals.cache import config_hash, load_frame_proposals
from binpick.proposals.identity import proposer_identity
from binpick.proposals.records import MaskRecord
from binpick.scoring.surroundings import (
    SAMPLE_STRIDE_PX,
    SURROUNDINGS_PAD_PX,
    depth_or_zero,
    occlusion_score,
    outline_depth_steps,
    separation_score,
)

logger = logging.getLogger(__name__)

DEPTH_STD_NORMALISER_M = 0.02  # var_score: "standard deviation normalised by 2 cm, capped" at 1
IDEAL_AREA_RANGE = (0.02, 0.05)  # area_score_range: the ideal area, 2 %-5 % of the image (thesis code)
METRIC_AREA_BAND = (0.5, 1.5)  # metric_area_score: no penalty from half to 1.5 times the frame's typical object area
TYPICAL_AREA_KERNEL = math.log(1.3)  # typical_object_area_m2: the width of its kernel in log area
# typical_object_area_m2: a candidate's weight is (1 - separation_score) to this power, chosen on a
# development split of the cell shift (seed 2, not the reported seed: docs/lab-notes/2026-12-21-*.md)
TYPICAL_AREA_SEPARATION_POWER = 3
AREA_UPPER_LIMIT = 0.15  # area_score_upper_limit: penalise only above a limit "around 15 %"
COMPACTNESS_EPSILON = 1e-6  # Polsby-Popper: C = 4*pi*|M| / (P^2 + 1e-6)

METADATA_KEY = b"binpick"

COLUMNS = {  # the table's columns and dtypes, in order
    "frame_id": "str",
    "mask_id": "int64",
    "area_px": "int64",
    "area_norm": "float64",
    "depth_score": "float64",
    "depth_std_m": "float64",
    "var_score": "float64",
    "depth_inpainted": "bool",
    "area_score_range": "float64",
    "area_score_upper_limit": "float64",
    "area_score_gt_relative": "float64",
    "area_m2": "float64",
    "compactness": "float64",
    "shape_score": "float64",
    "edge_dist_px": "int64",
    "border_penalty": "float64",
    "occlusion_score": "float64",
    "separation_score": "float64",
    "predicted_iou": "float64",
    "stability_score": "float64",
    "sam_iou_score": "float64",
    "sam_stability_score": "float64",
    "gt_instance_id": "int64",
    "iou": "float64",
    "precision": "float64",
    "recall": "float64",
    "f1": "float64",
    "gt_visible_fraction": "float64",
    "has_ground_truth": "bool",
}


def valid_depth(values_m: np.ndarray) -> np.ndarray:
    """The valid depth values (finite, > 0) of a 1-D array of depths in metres."""
    return values_m[np.isfinite(values_m) & (values_m > 0)]


def depth_statistics(values_m: np.ndarray) -> tuple[float, float]:
    """(median, standard deviation) in metres of 1-D valid depths; (NaN, NaN) when there is none."""
    if values_m.size == 0:
        return math.nan, math.nan
    return float(np.median(values_m)), float(np.std(values_m))


def var_score(depth_std_m: np.ndarray) -> np.ndarray:
    """`min(std / 0.02 m, 1)` per mask; NaN stays NaN."""
    return np.minimum(np.asarray(depth_std_m, dtype=np.float64) / DEPTH_STD_NORMALISER_M, 1.0)


def area_score_range(area_norm: np.ndarray) -> np.ndarray:
    """Thesis code: `(0.02 - a)/0.02` below 2 % of the image, `(a - 0.05)/0.05` above 5 %, else 0."""
    a = np.asarray(area_norm, dtype=np.float64)
    low, high = IDEAL_AREA_RANGE
    return np.where(a < low, (low - a) / low, np.where(a > high, (a - high) / high, 0.0))


def area_score_upper_limit(area_norm: np.ndarray) -> np.ndarray:
    """`(a - 0.15)/0.15` above 15 % of the image, else 0."""
    a = np.asarray(area_norm, dtype=np.float64)
    return np.where(a > AREA_UPPER_LIMIT, (a - AREA_UPPER_LIMIT) / AREA_UPPER_LIMIT, 0.0)


def metric_area_m2(area_px: np.ndarray, depth_m: np.ndarray, fx_px: float, fy_px: float) -> np.ndarray:
    """Area (N,) in square metres of masks of `area_px` pixels at median depth `depth_m` (N,),
    metres: each pixel covers (z / fx) x (z / fy) of a surface facing the camera."""
    return area_px * depth_m**2 / (fx_px * fy_px)


def typical_object_area_m2(area_m2: np.ndarray, separation: np.ndarray) -> float:
    """The area, square metres, of a frame's typical object, from its candidate masks alone (no
    ground truth, no model): a bin holds many parts of one kind, and a mask that stands out from
    its surroundings in depth (low `separation_score`) is more often a whole part than a face
    of one or a merge. The mode of the candidates' log area, each weighted by (1 - separation)
    to the power TYPICAL_AREA_SEPARATION_POWER (the masks that stand out most decide it), under
    a Gaussian kernel of width TYPICAL_AREA_KERNEL; NaN without a candidate of area."""
    keep = np.isfinite(area_m2) & (area_m2 > 0) & np.isfinite(separation)
    if not keep.any():
        return math.nan
    log_area = np.log(area_m2[keep])
    grid = np.linspace(log_area.min(), log_area.max(), 200)
    weight = (1 - separation[keep]) ** TYPICAL_AREA_SEPARATION_POWER
    density = np.exp(-0.5 * ((grid[:, None] - log_area[None, :]) / TYPICAL_AREA_KERNEL) ** 2) @ weight
    return float(np.exp(grid[np.argmax(density)]))


def metric_area_score(area_m2: np.ndarray, typical_m2: float) -> np.ndarray:
    """The area penalty in world units: `(lo - a)/lo` below lo, `(a - hi)/hi` above hi, else 0,
    with [lo, hi] = METRIC_AREA_BAND times the frame's typical object area `typical_m2` (the
    thesis's range term, with a band that moves with the parts instead of 2 %-5 % of the
    image); 0 for every mask when the typical area is unknown (NaN), and for a mask without
    area (NaN)."""
    if not math.isfinite(typical_m2):
        return np.zeros(len(area_m2))
    low, high = (typical_m2 * f for f in METRIC_AREA_BAND)
    a = np.nan_to_num(np.asarray(area_m2, dtype=np.float64), nan=low)
    return np.where(a < low, (low - a) / low, np.where(a > high, (a - high) / high, 0.0))


def area_score_gt_relative(area_norm: np.ndarray, gt_mean_area_fraction: float) -> np.ndarray:
    """`|a - a_gt| / a_gt`, `a_gt` the dataset's mean ground-truth area fraction (NaN gives NaN)."""
    a = np.asarray(area_norm, dtype=np.float64)
    return np.abs(a - gt_mean_area_fraction) / gt_mean_area_fraction


def mask_outlines(mask_u8: np.ndarray) -> list[tuple[np.ndarray, int]]:
    """Every outline of a C-contiguous (h, w) uint8 mask (non-zero = inside), as (points, depth).

    `points` (n, 2) int32: the (x, y) pixel centres of the outline's boundary pixels, in order
    (`cv2.findContours`, every pixel kept); `depth` its nesting: 0 an outer outline, 1 a
    hole in it, 2 an island inside that hole, and so on. The one outline definition of
    the project: the shape score's perimeter and the report's overlay figures use it.
    """
    contours, hierarchy = cv2.findContours(mask_u8, cv2.RETR_TREE, cv2.CHAIN_APPROX_NONE)
    parents = hierarchy[0][:, 3] if contours else np.zeros(0, dtype=np.int64)
    outlines = []
    for contour, parent in zip(contours, parents):
        depth = 0
        while parent >= 0:
            depth, parent = depth + 1, parents[parent]
        outlines.append((contour.reshape(-1, 2), depth))
    return outlines


def contour_perimeter_px(mask_u8: np.ndarray) -> float:
    """Sum of `cv2.arcLength(c, True)` over the outer outlines (`mask_outlines`, depth 0) of a
    C-contiguous (h, w) uint8 mask, pixels; holes and islands in them are left out."""
    return float(sum(cv2.arcLength(points, True) for points, depth in mask_outlines(mask_u8) if depth == 0))


def compactness(area_px: np.ndarray, perimeter_px: np.ndarray) -> np.ndarray:
    """Polsby-Popper `C = 4*pi*|M| / (P^2 + 1e-6)` (about 1 for a disc, near 0 for a thin strip)."""
    p = np.asarray(perimeter_px, dtype=np.float64)
    return 4 * np.pi * np.asarray(area_px, dtype=np.float64) / (p**2 + COMPACTNESS_EPSILON)


def shape_score(compactness_: np.ndarray) -> np.ndarray:
    """`1 / (C + 1)` (thesis code). A mask without contour is empty, so C = 0 and the score is 1."""
    return 1.0 / (np.asarray(compactness_, dtype=np.float64) + 1.0)


def edge_distance_px(bbox_xywh: np.ndarray, image_size: tuple[int, int]) -> np.ndarray:
    """`min(x_min, W - x_max, y_min, H - y_max)` per mask from (N, 4) integer XYWH bboxes, pixels.

    SAM's convention: `x_max = x + w` and `y_max = y + h` are the last column and row of
    the mask. As in the thesis, a mask touching the left or top border is at distance 0,
    one touching the right or bottom border at distance 1.
    """
    h, w = image_size
    x, y, bw, bh = np.asarray(bbox_xywh, dtype=np.int64).reshape(-1, 4).T
    return np.minimum.reduce([x, w - (x + bw), y, h - (y + bh)])


def border_penalty(edge_dist_px: np.ndarray) -> np.ndarray:
    """`1 / (edge_dist + 1)`: 1 at the image border, falling with the distance in pixels."""
    return 1.0 / (np.asarray(edge_dist_px, dtype=np.float64) + 1.0)


def sam_penalty(confidence: np.ndarray) -> np.ndarray:
    """`1 - confidence` (predicted_iou or stability_score): higher confidence, lower penalty."""
    return 1.0 - np.asarray(confidence, dtype=np.float64)


def padded_window(
    bbox_xywh: np.ndarray, image_size: tuple[int, int], pad_px: int, align: int = 1
) -> tuple[slice, slice]:
    """The (rows, columns) slices of an XYWH integer bbox (SAM's inclusive `x + w`, `y + h`)
    grown by `pad_px` on every side, its start moved back to a multiple of `align`, and cut
    to the image."""
    x, y, w, h = (int(v) for v in bbox_xywh)
    height, width = image_size
    top, left = max(y - pad_px, 0), max(x - pad_px, 0)
    return np.s_[
        top - top % align : min(y + h + 1 + pad_px, height), left - left % align : min(x + w + 1 + pad_px, width)
    ]


def mask_measurements(frame: Frame, records: list[MaskRecord], bboxes: np.ndarray) -> dict[str, np.ndarray]:
    """Per record (N of them, none empty): depth median and std (m), inpainted flag, perimeter (px),
    occlusion and separation scores (`binpick.scoring.surroundings`, on the frame's own depth).

    Each mask is decoded once, in its bbox (`bboxes`, (N, 4) XYWH integers) grown by the
    surroundings' reach (`decode_window`); all its pixels lie in the bbox (checked against
    the record's area).
    """
    n = len(records)
    measured = {
        name: np.empty(n)
        for name in ("depth_score", "depth_std_m", "perimeter_px", "occlusion_score", "separation_score")
    }
    measured["depth_inpainted"] = np.zeros(n, dtype=bool)
    filled, surroundings_depth = None, depth_or_zero(frame.depth_m)
    for i, (record, bbox) in enumerate(zip(records, bboxes)):
        window = padded_window(bbox, frame.shape, SURROUNDINGS_PAD_PX, SAMPLE_STRIDE_PX)
        crop = padded_window(bbox, frame.shape, 0)
        around = decode_window(record["segmentation"], *window)
        mask_u8 = np.ascontiguousarray(
            around[tuple(slice(c.start - w.start, c.stop - w.start) for c, w in zip(crop, window))]
        )
        if cv2.countNonZero(mask_u8) != record["area"]:
            raise ValueError(
                f"frame {frame.frame_id}: bbox {record['bbox']} does not hold its record's mask of {record['area']} px"
            )
        mask = mask_u8.view(bool)
        values = valid_depth(frame.depth_m[crop][mask])
        if values.size == 0:
            if filled is None:
                filled = inpaint_missing_depth(frame.depth_m)
            values = valid_depth(filled[crop][mask])
            measured["depth_inpainted"][i] = True
        measured["depth_score"][i], measured["depth_std_m"][i] = depth_statistics(values)
        measured["perimeter_px"][i] = contour_perimeter_px(mask_u8)
        steps, references = outline_depth_steps(around, surroundings_depth[window])
        measured["occlusion_score"][i] = occlusion_score(steps, references)
        measured["separation_score"][i] = separation_score(steps)
    return measured


def match_ground_truth(
    rles: list[dict], area_px: np.ndarray, instances: tuple[Instance, ...] | None, defined: np.ndarray | None
) -> dict[str, np.ndarray]:
    """Per mask: the instance of highest IoU and the mask's IoU, precision, recall, F1 against it,
    on the pixels `defined` (H, W) bool only where not None (`Frame.ground_truth_defined`).

    NaN metrics without ground truth; metrics 0 when the mask overlaps no instance. The
    instance id is -1 and the visible fraction NaN in both cases.
    """
    n = len(rles)
    unmatched = {"gt_instance_id": np.full(n, -1, dtype=np.int64), "gt_visible_fraction": np.full(n, np.nan)}
    if instances is None:
        return unmatched | {m: np.full(n, np.nan) for m in METRICS}
    if not instances:
        return unmatched | {m: np.zeros(n) for m in METRICS}
    metrics = frame_pair_metrics(rles, area_px, instances, defined)
    best = np.argmax(metrics.iou, axis=1)
    rows = np.arange(n)
    matched = metrics.iou[rows, best] > 0
    ids = np.array([i.instance_id for i in instances], dtype=np.int64)
    visible = np.array([np.nan if i.visible_fraction is None else i.visible_fraction for i in instances])
    return {
        "gt_instance_id": np.where(matched, ids[best], -1),
        "gt_visible_fraction": np.where(matched, visible[best], np.nan),
        **{m: getattr(metrics, m)[rows, best] for m in METRICS},
    }


def empty_table() -> pd.DataFrame:
    return pd.DataFrame({name: pd.Series(dtype=dtype) for name, dtype in COLUMNS.items()})


def frame_features(frame: Frame, records: list[MaskRecord], gt_mean_area_fraction: float) -> tuple[pd.DataFrame, int]:
    """The feature rows of a frame's proposals (columns `COLUMNS`, record order) and the zero-area count.

    `mask_id` is the record's index in `records`; records of zero area get no row.
    `gt_mean_area_fraction` is `a_gt` of `area_score_gt_relative` (NaN when unknown).
    """
    area_all = np.array([r["area"] for r in records], dtype=np.int64)
    mask_id = np.nonzero(area_all > 0)[0]
    kept = [records[i] for i in mask_id]
    if not kept:
        return empty_table(), len(records)
    h, w = frame.shape
    area_px = area_all[mask_id]
    area_norm = area_px / (h * w)
    bboxes = np.rint(np.array([r["bbox"] for r in kept], dtype=np.float64)).astype(np.int64)
    measured = mask_measurements(frame, kept, bboxes)
    compactness_ = compactness(area_px, measured["perimeter_px"])
    edge_dist = edge_distance_px(bboxes, (h, w))
    predicted_iou = np.array([r["predicted_iou"] for r in kept], dtype=np.float64)
    stability = np.array([r["stability_score"] for r in kept], dtype=np.float64)
    columns = {
        "frame_id": frame.frame_id,
        "mask_id": mask_id,
        "area_px": area_px,
        "area_norm": area_norm,
        "depth_score": measured["depth_score"],
        "depth_std_m": measured["depth_std_m"],
        "var_score": var_score(measured["depth_std_m"]),
        "depth_inpainted": measured["depth_inpainted"],
        "area_score_range": area_score_range(area_norm),
        "area_score_upper_limit": area_score_upper_limit(area_norm),
        "area_score_gt_relative": area_score_gt_relative(area_norm, gt_mean_area_fraction),
        "area_m2": metric_area_m2(area_px, measured["depth_score"], frame.intrinsics.fx, frame.intrinsics.fy),
        "compactness": compactness_,
        "shape_score": shape_score(compactness_),
        "edge_dist_px": edge_dist,
        "border_penalty": border_penalty(edge_dist),
        "occlusion_score": measured["occlusion_score"],
        "separation_score": measured["separation_score"],
        "predicted_iou": predicted_iou,
        "stability_score": stability,
        "sam_iou_score": sam_penalty(predicted_iou),
        "sam_stability_score": sam_penalty(stability),
        **match_ground_truth([r["segmentation"] for r in kept], area_px, frame.instances, frame.ground_truth_defined),
        "has_ground_truth": frame.has_ground_truth,
    }
    return pd.DataFrame(columns)[list(COLUMNS)].astype(COLUMNS), len(records) - len(kept)


def gt_mean_area_fraction(frames: Iterable[Frame]) -> float:
    """Mean area fraction `|instance| / (H*W)` over all ground-truth instances of the frames; NaN if none."""
    fractions = [instance.mask.sum() / instance.mask.size for f in frames for instance in (f.instances or ())]
    return float(np.mean(fractions)) if fractions else math.nan


def frame_entry(frame: Frame, proposals: int, zero_area_skipped: int) -> dict:
    """A frame's entry in the metadata's `frames` (`proposals` counts every cached record; `scene`
    is `Frame.scene`, what the tuning's folds group by).

    `instances_visible_95`: instances at least PICKABLE_VISIBLE_FRACTION visible; None
    (undefined) when an instance's visible fraction is unknown, never assumed. Those are
    counted in `instances_visibility_unknown` (the scorer leaves such a frame out of the
    pickable rate). A frame without ground truth has 0 instances.
    """
    instances = frame.instances or ()
    known = [i.visible_fraction for i in instances if i.visible_fraction is not None]
    unknown = len(instances) - len(known)
    whole = sum(v >= PICKABLE_VISIBLE_FRACTION for v in known)
    return {
        "frame_id": frame.frame_id,
        "scene": frame.scene,
        "has_ground_truth": frame.has_ground_truth,
        "proposals": proposals,
        "zero_area_skipped": zero_area_skipped,
        "instances": len(instances),
        "instances_visible_95": None if unknown else int(whole),
        "instances_visibility_unknown": unknown,
    }


def features_table(
    frame_ids: list[str], load_frame: Callable[[str], Frame], proposer_key: dict, cache_dir: Path
) -> tuple[pd.DataFrame, dict]:
    """Feature rows of every cached proposal of every frame (frame order, then record order) and the metadata.

    Two passes over the frames: the dataset's mean ground-truth area fraction, then the
    features. `proposer_key` is what the masks stage hashed
    (`binpick.proposals.runner.proposer_identity`). The metadata holds `frames` (one entry per
    frame in dataset order, see `frame_entry`), `proposer_hash`, `proposer` (the
    proposer's config) and `gt_mean_area_fraction` (None without ground truth).
    """
    a_gt = gt_mean_area_fraction(load_frame(f) for f in tqdm(frame_ids, desc="ground-truth areas", unit="frame"))
    proposer_hash = config_hash(proposer_key)
    tables, entries, inpainted_frames = [], [], []
    for frame_id in tqdm(frame_ids, desc="features", unit="frame"):
        frame = load_frame(frame_id)
        records = load_frame_proposals(cache_dir, frame, proposer_hash).records
        rows, zero_area = frame_features(frame, records, a_gt)
        if zero_area:
            logger.info("frame %s: %d mask(s) of zero area skipped", frame_id, zero_area)
        if rows["depth_inpainted"].any():
            inpainted_frames.append(frame_id)
        tables.append(rows)
        entries.append(frame_entry(frame, len(records), zero_area))
    table = pd.concat([empty_table(), *tables], ignore_index=True).astype(COLUMNS)
    logger.info(
        "features: %d frames, %d rows, %d zero-area masks skipped, %d frame(s) without proposals, "
        "%d frame(s) needed inpainted depth %s, mean ground-truth area fraction %s",
        len(entries),
        len(table),
        sum(e["zero_area_skipped"] for e in entries),
        sum(e["proposals"] == 0 for e in entries),
        len(inpainted_frames),
        inpainted_frames,
        a_gt,
    )
    metadata = {
        "frames": entries,
        "proposer_hash": proposer_hash,
        "proposer": proposer_key["config"],
        "gt_mean_area_fraction": None if math.isnan(a_gt) else a_gt,
    }
    return table, metadata


def write_features(path: Path, table: pd.DataFrame, metadata: dict) -> None:
    """Write the table as Parquet with `metadata` as JSON under the schema key `b"binpick"`,
    atomically (`write_atomically`: raises OSError naming `path` when the write fails)."""
    arrow = pa.Table.from_pandas(table, preserve_index=False)
    arrow = arrow.replace_schema_metadata(
        {**(arrow.schema.metadata or {}), METADATA_KEY: json.dumps(metadata).encode()}
    )
    parquet = pa.BufferOutputStream()
    pq.write_table(arrow, parquet)
    write_atomically(Path(path), parquet.getvalue().to_pybytes())


def read_features(path: Path) -> tuple[pd.DataFrame, dict]:
    """The table and metadata written by `write_features`.

    Raises DatasetError naming the file when it is missing, not Parquet, or lacks the metadata.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, "no features file; run the features stage")
    try:
        arrow = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise DatasetError(path, f"not a Parquet file ({type(exc).__name__}: {exc})") from None
    raw = (arrow.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise DatasetError(path, f"Parquet file lacks the {METADATA_KEY.decode()!r} metadata; run the features stage")
    try:
        metadata = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DatasetError(path, f"{METADATA_KEY.decode()!r} metadata is not JSON ({exc})") from None
    return arrow.to_pandas(), metadata


def read_proposer_features(config: Config) -> tuple[pd.DataFrame, dict]:
    """The features table of `config`'s dataset and proposer (`read_features`), checked to be made
    by that proposer configuration: raises DatasetError naming the file otherwise."""
    path = features_path(config.dataset.name, config.proposals.backend)
    table, metadata = read_features(path)
    expected = config_hash(proposer_identity(config.proposals))
    if metadata["proposer_hash"] != expected:
        raise DatasetError(
            path,
            f"made by another proposer configuration (hash {metadata['proposer_hash'][:12]}) than "
            f"the config says (hash {expected[:12]}); rerun the masks and features stages "
            f"(dvc repro) or select the proposals config the table was made with",
        )
    return table, metadata
