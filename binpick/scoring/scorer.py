"""The thesis's scoring: weighted per-mask penalties, the best mask per frame, and its evaluation.

`score = w.depth*depth_score + w.var*var_score + w.area*area_score + w.shape*shape_score
+ w.border*border_penalty + w.sam_iou*sam_iou_score + w.sam_stability*sam_stability_score`
(the thesis) `+ w.occlusion*occlusion_score + w.separation*separation_score` (beyond it, weight 0
in the thesis's configurations: `binpick.scoring.surroundings`); the *best mask* of a frame is
its candidate with the lowest score, the *topmost mask* its candidate with the lowest median
depth. Ties go to the lower mask id.

Candidates are the rows of the features table that pass the confidence filter and have a
depth (a mask with no depth even after inpainting is not a candidate: neither score
nor topmost can rank it). Everything is vectorised over candidates and over many weight
vectors at once, so that sweeping thousands of weight settings is cheap.

A frame is *evaluated* when it has ground truth and at least one candidate. With no
evaluated frame (no frame at all, or no candidate anywhere: depth all missing, a filter
that keeps nothing) every mean is undefined, None in the metrics JSON, never 0. The
pickable rate is undefined for a frame whose ground truth lacks visible fractions (a
capture's masks say nothing about occlusion): such frames are counted
(`frames_pickability_unknown`) and left out of the rate, never counted as not pickable.
"""

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from binpick.core.config import AreaConfig, FilterConfig, WeightsConfig
from binpick.core.evaluation import METRICS, PICKABLE_MIN_IOU, PICKABLE_VISIBLE_FRACTION
from binpick.scoring.features import metric_area_score, typical_object_area_m2

WEIGHT_NAMES = (
    "depth",
    "var",
    "area",
    "shape",
    "border",
    "sam_iou",
    "sam_stability",
    "occlusion",
    "separation",
    "metric_area",
)
TERM_COLUMNS = {
    "depth": "depth_score",
    "var": "var_score",
    "area": None,
    "shape": "shape_score",
    "border": "border_penalty",
    "sam_iou": "sam_iou_score",
    "sam_stability": "sam_stability_score",
    "occlusion": "occlusion_score",
    "separation": "separation_score",
    "metric_area": "metric_area_score",  # computed per frame from its candidates (`candidate_rows`)
}
AREA_COLUMNS = {
    "range": "area_score_range",
    "upper_limit": "area_score_upper_limit",
    "gt_relative": "area_score_gt_relative",
}  # one per mode of binpick.core.config.AREA_MODES
SUMMARY_METRICS = (*METRICS, "pickable_rate")  # the means of a choice (best or topmost) in the metrics JSON
CHOICES = ("best", "topmost")
CHOSEN_MASK_COLUMNS = tuple(f"{choice}_mask_id" for choice in CHOICES)  # of per_frame_table


def weight_vector(weights: WeightsConfig) -> np.ndarray:
    """(10,) weights in WEIGHT_NAMES order (the schema has checked them: finite, >= 0)."""
    return np.array([float(getattr(weights, name)) for name in WEIGHT_NAMES])


def write_configurations(path: Path, configurations: dict[str, WeightsConfig]) -> None:
    """The weight configurations, in their order, as JSON `{name: {weight: value}}`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({name: asdict(w) for name, w in configurations.items()}, indent=1) + "\n")


@dataclass(frozen=True)
class Candidates:
    """The candidates of every frame, grouped by frame (frames in dataset order).

    F frames, of which F' have at least one candidate; N candidates in all.
    """

    frame_ids: list[str]  # (F,)
    has_ground_truth: np.ndarray  # (F,) bool
    visibility_known: np.ndarray  # (F,) bool: ground truth whose every instance has a visible fraction
    terms: np.ndarray  # (N, 10) float64, columns in WEIGHT_NAMES order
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

    @property
    def evaluated(self) -> np.ndarray:
        """(F',) bool: which frames with candidates have ground truth (the evaluated frames)."""
        return self.has_ground_truth[self.candidate_frames]


def passes_prefilter(predicted_iou: np.ndarray, stability_score: np.ndarray, filter_cfg: FilterConfig) -> np.ndarray:
    """(N,) bool: the masks the pre-filter keeps, of `predicted_iou` and `stability_score` (N,)
    each above its threshold in `filter_cfg` (None: no threshold)."""
    keep = np.ones(len(predicted_iou), dtype=bool)
    if filter_cfg.predicted_iou_above is not None:
        keep &= np.asarray(predicted_iou) > filter_cfg.predicted_iou_above
    if filter_cfg.stability_score_above is not None:
        keep &= np.asarray(stability_score) > filter_cfg.stability_score_above
    return keep


def candidate_rows(table: pd.DataFrame, frame_ids: list[str], filter_cfg: FilterConfig) -> pd.DataFrame:
    """The rows of the features table that are candidates (valid depth, through the pre-filter),
    in frame order then mask order, with `_frame` the index of their frame in `frame_ids` and
    `metric_area_score`, the metric area term against the typical object area of the frame's
    candidates (`binpick.scoring.features.typical_object_area_m2`)."""
    keep = table["depth_score"].notna().to_numpy() & passes_prefilter(
        table["predicted_iou"].to_numpy(), table["stability_score"].to_numpy(), filter_cfg
    )
    unknown = sorted(set(table["frame_id"]) - set(frame_ids))
    if unknown:
        raise ValueError(f"features table has rows of frames its metadata does not list: {unknown[:5]}")
    position = {f: i for i, f in enumerate(frame_ids)}
    rows = table[keep].assign(_frame=lambda t: t["frame_id"].map(position).astype(np.int64))
    rows = rows.sort_values(["_frame", "mask_id"], kind="stable")
    score = np.zeros(len(rows))
    frame_index = rows["_frame"].to_numpy()
    area, separation = rows["area_m2"].to_numpy(np.float64), rows["separation_score"].to_numpy(np.float64)
    for start, end in zip(*_segments(frame_index)):
        score[start:end] = metric_area_score(
            area[start:end], typical_object_area_m2(area[start:end], separation[start:end])
        )
    return rows.assign(metric_area_score=score)


def _segments(sorted_index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends) of the runs of equal values of a sorted array."""
    _, starts = np.unique(sorted_index, return_index=True)
    return starts, np.append(starts[1:], len(sorted_index)).astype(np.int64)


def term_matrix(rows: pd.DataFrame, area: AreaConfig) -> np.ndarray:
    """(N, 10) the candidates' terms in WEIGHT_NAMES order, the area term of `area.mode`; NaN is refused."""
    columns = [AREA_COLUMNS[area.mode] if c is None else c for c in TERM_COLUMNS.values()]
    terms = rows[columns].to_numpy(dtype=np.float64).reshape(len(rows), len(columns))
    if np.isnan(terms).any():
        bad = sorted({columns[j] for j in np.nonzero(np.isnan(terms).any(axis=0))[0]})
        needs_gt = AREA_COLUMNS["gt_relative"] in bad
        hint = " (area.mode=gt_relative needs a dataset with ground truth)" if needs_gt else ""
        raise ValueError(f"features table has NaN in {bad} for candidates{hint}")
    return terms


def candidates(table: pd.DataFrame, frames: list[dict], filter_cfg: FilterConfig, area: AreaConfig) -> Candidates:
    """Candidates from a features table and its frame list (`metadata["frames"]` of the table,
    entries of `binpick.scoring.features.frame_entry`). Any of them may be empty."""
    frame_ids = [f["frame_id"] for f in frames]
    rows = candidate_rows(table, frame_ids, filter_cfg)
    frame_index = rows["_frame"].to_numpy(dtype=np.int64)
    candidate_frames, starts = np.unique(frame_index, return_index=True)
    has_ground_truth = np.array([bool(f["has_ground_truth"]) for f in frames], dtype=bool)
    return Candidates(
        frame_ids=frame_ids,
        has_ground_truth=has_ground_truth,
        visibility_known=has_ground_truth
        & np.array([f["instances_visibility_unknown"] == 0 for f in frames], dtype=bool),
        terms=term_matrix(rows, area),
        frame_index=frame_index,
        mask_id=rows["mask_id"].to_numpy(dtype=np.int64),
        starts=starts,
        candidate_frames=candidate_frames,
        metrics={m: rows[m].to_numpy(dtype=np.float64) for m in METRICS},
        gt_instance_id=rows["gt_instance_id"].to_numpy(dtype=np.int64),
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

    `weights` (K, 10) or (10,). Returns (F', K) (or (F',) for one vector).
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
    instance (floor, wall) is not pickable. NaN (undefined) where it cannot be told: the
    frame has no ground truth, or its ground truth has an instance of unknown visible
    fraction (data without visible fractions), whichever mask was chosen.
    """
    visible = c.gt_visible_fraction[rows]
    matched = c.gt_instance_id[rows] >= 0
    ok = matched & (visible >= PICKABLE_VISIBLE_FRACTION) & (c.metrics["iou"][rows] >= PICKABLE_MIN_IOU)
    unknown = ~c.visibility_known[c.frame_index[rows]] | (matched & np.isnan(visible))
    return np.where(unknown, np.nan, ok.astype(float))


def mean_or_none(values: np.ndarray) -> float | None:
    """Mean of the defined (non-NaN) values of a 1-D array; None when there is none."""
    defined = values[~np.isnan(values)]
    return float(defined.mean()) if defined.size else None


def mean_metrics(c: Candidates, rows: np.ndarray) -> dict:
    """SUMMARY_METRICS -> mean over the evaluated frames of the chosen rows (`rows` (F',), one per
    frame with candidates); None where no frame defines the metric."""
    chosen = rows[c.evaluated]
    result = {m: mean_or_none(c.metrics[m][chosen]) for m in METRICS}
    result["pickable_rate"] = mean_or_none(pickable(c, chosen))
    return result


def many_weights_f1(c: Candidates, weights: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """Mean best-mask F1 over evaluated frames for each of K weight vectors (K, 10) -> (K,), NaN without one.

    Used by benchmarks/scorer_speed.py, the documented measure of the scorer's speed."""
    f1 = c.metrics["f1"]
    out = np.empty(len(weights))
    for start in range(0, len(weights), chunk):
        rows = best_rows(c, weights[start : start + chunk])[c.evaluated]
        out[start : start + chunk] = f1[rows].mean(axis=0) if len(rows) else np.nan
    return out


def per_frame_columns() -> list[str]:
    """The columns of `per_frame_table`, in order."""
    terms = [f"best_{name}_{kind}" for name in WEIGHT_NAMES for kind in ("term", "weighted")]
    evaluation = [f"{who}_{m}" for who in CHOICES for m in (*METRICS, "pickable")]
    return [
        "frame_id",
        "has_ground_truth",
        "candidates",
        "best_mask_id",
        "topmost_mask_id",
        *terms,
        "best_score",
        "best_edge_dist_px",
        *evaluation,
    ]


def per_frame_table(c: Candidates, weights: np.ndarray) -> pd.DataFrame:
    """One row per frame (F rows, dataset order, columns `per_frame_columns()`): chosen mask ids,
    every term and weighted term (dimensionless) and the total score of the best mask, its
    distance to the image border (pixels), and the metrics of both choices.

    Frames without candidates have empty choices (NaN, mask ids <NA>); frames without ground
    truth have no metrics; pickable is NaN where it is undefined (see `pickable`).
    """
    table = pd.DataFrame(
        {
            "frame_id": pd.Series(c.frame_ids, dtype=object),
            "has_ground_truth": c.has_ground_truth,
            "candidates": np.bincount(c.frame_index, minlength=len(c.frame_ids)),
        }
    )
    table = table.reindex(columns=per_frame_columns()).astype({"best_mask_id": "Int64", "topmost_mask_id": "Int64"})
    at = c.candidate_frames
    chosen = {"best": best_rows(c, weights), "topmost": topmost_rows(c)}
    for who, rows in chosen.items():
        table.loc[at, f"{who}_mask_id"] = c.mask_id[rows]
        for m in METRICS:
            table.loc[at, f"{who}_{m}"] = np.where(c.evaluated, c.metrics[m][rows], np.nan)
        table.loc[at, f"{who}_pickable"] = pickable(c, rows)
    best = chosen["best"]
    for j, name in enumerate(WEIGHT_NAMES):
        table.loc[at, f"best_{name}_term"] = c.terms[best, j]
        table.loc[at, f"best_{name}_weighted"] = c.terms[best, j] * weights[j]
    table.loc[at, "best_score"] = c.terms[best] @ weights
    table.loc[at, "best_edge_dist_px"] = c.edge_dist_px[best]
    return table


def ranked_frame_id(requested: str | None, frame_ids: list[str]) -> str | None:
    """The frame of the ranked-candidates view: `requested` (`output.ranked_frame`), else the
    first frame; None for a dataset without frames. A requested frame must exist."""
    if requested is not None and requested not in frame_ids:
        raise ValueError(f"output.ranked_frame: frame {requested!r} is not in the features table")
    return requested or (frame_ids[0] if frame_ids else None)


def ranked_candidates(c: Candidates, frame_id: str | None, weights: np.ndarray, k: int) -> pd.DataFrame:
    """The top-k candidates of one frame by score, each weighted term as a column (why a mask won).

    Columns `rank` (1 = best), `mask_id`, `<name>_weighted` per WEIGHT_NAMES, `score`, METRICS.
    No row when `frame_id` is None (a dataset without frames) or the frame has no candidate.
    """
    if frame_id is not None and frame_id not in c.frame_ids:
        raise ValueError(f"frame {frame_id!r} is not in the features table")
    rows = (
        np.zeros(0, dtype=np.int64) if frame_id is None else np.nonzero(c.frame_index == c.frame_ids.index(frame_id))[0]
    )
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
    """The metrics JSON of one configuration (`weights` (10,)): `choices_summary` of its best masks."""
    return choices_summary(c, best_rows(c, weights))


def choices_summary(c: Candidates, best: np.ndarray) -> dict:
    """The metrics JSON of a choice of best masks (`best` (F',), one candidate row per frame with
    candidates): means of best and topmost (`mean_metrics`), and the counts.

    `frames_evaluated`: frames with ground truth and a candidate (the means' frames);
    `frames_pickability_unknown`: those of them whose pickability is undefined (left out of
    `pickable_rate`); `candidates_per_frame_mean` is None without frames.
    """
    pickability_unknown = c.evaluated & ~c.visibility_known[c.candidate_frames]
    return {
        "best": mean_metrics(c, best),
        "topmost": mean_metrics(c, topmost_rows(c)),
        "frames": len(c.frame_ids),
        "frames_evaluated": int(c.evaluated.sum()),
        "frames_pickability_unknown": int(pickability_unknown.sum()),
        "frames_without_ground_truth": int((~c.has_ground_truth).sum()),
        "frames_no_candidate": len(c.frames_no_candidate),
        "candidates": int(len(c.mask_id)),
        "candidates_per_frame_mean": float(len(c.mask_id) / len(c.frame_ids)) if c.frame_ids else None,
    }
