"""The thesis's scoring: weighted per-mask penalties, the best mask per frame, and its evaluation.

`score = w.depth*depth_score + w.var*var_score + w.area*area_score + w.shape*shape_score
+ w.border*border_penalty + w.sam_iou*sam_iou_score + w.sam_stability*sam_stability_score`
(the thesis); the *best mask* of a frame is its candidate with the lowest score, the
*topmost mask* its candidate with the lowest median depth. Ties go to the lower mask id.

Candidates are the rows of the features table that pass the confidence filter and have a
depth (a mask with no depth even after inpainting is not a candidate: neither score
nor topmost can rank it). Everything is vectorised over candidates and over many weight
vectors at once, so that sweeping thousands of weight settings is cheap.
"""

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from binpick.core.config import AreaConfig, FilterConfig, WeightsConfig
from binpick.core.evaluation import PICKABLE_MIN_IOU, PICKABLE_VISIBLE_FRACTION

WEIGHT_NAMES = ("depth", "var", "area", "shape", "border", "sam_iou", "sam_stability")
TERM_COLUMNS = {
    "depth": "depth_score", "var": "var_score", "area": None, "shape": "shape_score",
    "border": "border_penalty", "sam_iou": "sam_iou_score", "sam_stability": "sam_stability_score",
}
AREA_COLUMNS = {"range": "area_score_range", "upper_limit": "area_score_upper_limit",
                "gt_relative": "area_score_gt_relative"}
METRICS = ("iou", "precision", "recall", "f1")


def weight_vector(weights: WeightsConfig) -> np.ndarray:
    """(7,) weights in WEIGHT_NAMES order; NaN, infinite or negative weights are refused."""
    values = np.array([float(getattr(weights, name)) for name in WEIGHT_NAMES])
    bad = [f"weights.{n}={v}" for n, v in zip(WEIGHT_NAMES, values) if not math.isfinite(v) or v < 0]
    if bad:
        raise ValueError(f"weights must be finite and >= 0: {', '.join(bad)}")
    return values


@dataclass(frozen=True)
class Candidates:
    """The candidates of every frame, grouped by frame (frames in dataset order).

    F frames, of which F' have at least one candidate; N candidates in all.
    """

    frame_ids: list[str]  # (F,)
    has_ground_truth: np.ndarray  # (F,) bool
    terms: np.ndarray  # (N, 7) float64, columns in WEIGHT_NAMES order
    frame_index: np.ndarray  # (N,) index into frame_ids
    mask_id: np.ndarray  # (N,) the mask's index in its frame's proposal list
    starts: np.ndarray  # (F',) first candidate row of each frame with candidates
    candidate_frames: np.ndarray  # (F',) index into frame_ids of those frames
    metrics: dict[str, np.ndarray]  # METRICS -> (N,) against the matched instance (NaN without ground truth)
    gt_instance_id: np.ndarray  # (N,) the matched ground-truth instance, -1 when none
    gt_visible_fraction: np.ndarray  # (N,) of the matched instance, NaN when unknown or none
    edge_dist_px: np.ndarray  # (N,) distance of the mask to the image border, pixels

    @property
    def frames_no_candidate(self) -> list[str]:
        with_candidate = set(self.candidate_frames.tolist())
        return [f for i, f in enumerate(self.frame_ids) if i not in with_candidate]


def candidates(table: pd.DataFrame, frames: list[dict], filter_cfg: FilterConfig, area: AreaConfig) -> Candidates:
    """Candidates from a features table and its frame list (`metadata["frames"]` of the table)."""
    if area.mode not in AREA_COLUMNS:
        raise ValueError(f"area.mode must be one of {list(AREA_COLUMNS)}, got {area.mode!r}")
    keep = table["depth_score"].notna()
    if filter_cfg.predicted_iou_above is not None:
        keep &= table["predicted_iou"] > filter_cfg.predicted_iou_above
    if filter_cfg.stability_score_above is not None:
        keep &= table["stability_score"] > filter_cfg.stability_score_above
    frame_ids = [f["frame_id"] for f in frames]
    position = {f: i for i, f in enumerate(frame_ids)}
    rows = table[keep].assign(_frame=lambda t: t["frame_id"].map(position))
    rows = rows.sort_values(["_frame", "mask_id"], kind="stable")
    columns = [AREA_COLUMNS[area.mode] if c is None else c for c in TERM_COLUMNS.values()]
    terms = rows[columns].to_numpy(dtype=np.float64)
    if len(rows) and np.isnan(terms).any():
        bad = sorted({columns[j] for j in np.nonzero(np.isnan(terms).any(axis=0))[0]})
        hint = " (area.mode=gt_relative needs a dataset with ground truth)" if AREA_COLUMNS["gt_relative"] in bad else ""
        raise ValueError(f"features table has NaN in {bad} for candidates{hint}")
    frame_index = rows["_frame"].to_numpy()
    candidate_frames, starts = np.unique(frame_index, return_index=True)
    return Candidates(
        frame_ids=frame_ids,
        has_ground_truth=np.array([bool(f["has_ground_truth"]) for f in frames]),
        terms=terms,
        frame_index=frame_index,
        mask_id=rows["mask_id"].to_numpy(),
        starts=starts,
        candidate_frames=candidate_frames,
        metrics={m: rows[m].to_numpy(dtype=np.float64) for m in METRICS},
        gt_instance_id=rows["gt_instance_id"].to_numpy(),
        gt_visible_fraction=rows["gt_visible_fraction"].to_numpy(dtype=np.float64),
        edge_dist_px=rows["edge_dist_px"].to_numpy(dtype=np.float64),
    )


def segment_argmin(values: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Row index of the minimum of each segment, first on ties.

    `values` (N, K): K columns scored at once; `starts` (S,) the first row of each of S
    consecutive segments. Returns (S, K) row indices.
    """
    n = values.shape[0]
    minima = np.minimum.reduceat(values, starts, axis=0)  # (S, K)
    segment = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, n)))
    rows = np.where(values == minima[segment], np.arange(n)[:, None], n)
    return np.minimum.reduceat(rows, starts, axis=0)


def best_rows(c: Candidates, weights: np.ndarray) -> np.ndarray:
    """The best mask's candidate row per frame with candidates, for each weight vector.

    `weights` (K, 7) or (7,). Returns (F', K) (or (F',) for one vector).
    """
    w = np.atleast_2d(weights)
    rows = segment_argmin(c.terms @ w.T, c.starts) if len(c.starts) else np.zeros((0, len(w)), dtype=int)
    return rows[:, 0] if np.ndim(weights) == 1 else rows


def topmost_rows(c: Candidates) -> np.ndarray:
    """The topmost mask's candidate row (lowest median depth) per frame with candidates, (F',)."""
    if not len(c.starts):
        return np.zeros(0, dtype=int)
    return segment_argmin(c.terms[:, [WEIGHT_NAMES.index("depth")]], c.starts)[:, 0]


def pickable(c: Candidates, rows: np.ndarray) -> np.ndarray:
    """(len(rows),) float: 1 where the chosen mask is a free object a robot can take first, else 0.

    Free: the matched instance is at least PICKABLE_VISIBLE_FRACTION visible (nothing lies
    on it) and the mask is that object (IoU >= PICKABLE_MIN_IOU). A mask matching no
    instance (floor, wall) is not pickable. NaN where the matched instance's visible
    fraction is unknown (data without visible fractions).
    """
    visible = c.gt_visible_fraction[rows]
    matched = c.gt_instance_id[rows] >= 0
    ok = matched & (visible >= PICKABLE_VISIBLE_FRACTION) & (c.metrics["iou"][rows] >= PICKABLE_MIN_IOU)
    return np.where(matched & np.isnan(visible), np.nan, ok.astype(float))


def mean_metrics(c: Candidates, rows: np.ndarray) -> dict:
    """Means over evaluated frames (with ground truth and a candidate) of the chosen rows' metrics."""
    evaluated = c.has_ground_truth[c.candidate_frames]
    chosen = rows[evaluated]
    result = {m: (float(c.metrics[m][chosen].mean()) if len(chosen) else None) for m in METRICS}
    rate = pickable(c, chosen)
    result["pickable_rate"] = float(np.nanmean(rate)) if len(chosen) and not np.isnan(rate).all() else None
    return result


def many_weights_f1(c: Candidates, weights: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """Mean best-mask F1 over evaluated frames for each of K weight vectors (K, 7) -> (K,)."""
    evaluated = c.has_ground_truth[c.candidate_frames]
    f1 = c.metrics["f1"]
    out = np.empty(len(weights))
    for start in range(0, len(weights), chunk):
        rows = best_rows(c, weights[start:start + chunk])[evaluated]
        out[start:start + chunk] = f1[rows].mean(axis=0) if len(rows) else np.nan
    return out


def per_frame_table(c: Candidates, weights: np.ndarray) -> pd.DataFrame:
    """One row per frame: chosen mask ids, every weighted term and the total of the best mask, metrics of both.

    Frames without candidates have empty choices; frames without ground truth have no metrics.
    """
    best, top = best_rows(c, weights), topmost_rows(c)
    records = []
    for i, frame_id in enumerate(c.frame_ids):
        row: dict = {"frame_id": frame_id, "has_ground_truth": bool(c.has_ground_truth[i]),
                     "candidates": int((c.frame_index == i).sum())}
        where = np.nonzero(c.candidate_frames == i)[0]
        if len(where):
            b, t = best[where[0]], top[where[0]]
            row["best_mask_id"], row["topmost_mask_id"] = int(c.mask_id[b]), int(c.mask_id[t])
            for name, value, w in zip(WEIGHT_NAMES, c.terms[b], weights):
                row[f"best_{name}_term"] = float(value)
                row[f"best_{name}_weighted"] = float(w * value)
            row["best_score"] = float(c.terms[b] @ weights)
            row["best_edge_dist_px"] = float(c.edge_dist_px[b])
            for who, r in (("best", b), ("topmost", t)):
                for m in METRICS:
                    row[f"{who}_{m}"] = float(c.metrics[m][r]) if c.has_ground_truth[i] else np.nan
                row[f"{who}_pickable"] = float(pickable(c, np.array([r]))[0]) if c.has_ground_truth[i] else np.nan
        records.append(row)
    return pd.DataFrame(records)


def ranked_candidates(c: Candidates, frame_id: str, weights: np.ndarray, k: int) -> pd.DataFrame:
    """The top-k candidates of one frame by score, each weighted term as a column (why a mask won)."""
    if frame_id not in c.frame_ids:
        raise ValueError(f"frame {frame_id!r} is not in the features table")
    rows = np.nonzero(c.frame_index == c.frame_ids.index(frame_id))[0]
    scores = c.terms[rows] @ weights
    order = rows[np.lexsort((c.mask_id[rows], scores))][:k]
    table = pd.DataFrame({"rank": np.arange(1, len(order) + 1), "mask_id": c.mask_id[order]})
    for j, name in enumerate(WEIGHT_NAMES):
        table[f"{name}_weighted"] = c.terms[order, j] * weights[j]
    table["score"] = c.terms[order] @ weights
    for m in METRICS:
        table[m] = c.metrics[m][order]
    return table


def score_summary(c: Candidates, weights: np.ndarray) -> dict:
    """The metrics JSON of one configuration: means of best and topmost, and the frame counts."""
    evaluated = int(c.has_ground_truth[c.candidate_frames].sum())
    return {
        "best": mean_metrics(c, best_rows(c, weights)),
        "topmost": mean_metrics(c, topmost_rows(c)),
        "frames": len(c.frame_ids),
        "frames_evaluated": evaluated,
        "frames_without_ground_truth": int((~c.has_ground_truth).sum()),
        "frames_no_candidate": len(c.frames_no_candidate),
        "candidates": int(len(c.mask_id)),
        "candidates_per_frame_mean": float(len(c.mask_id) / len(c.frame_ids)) if c.frame_ids else 0.0,
    }
