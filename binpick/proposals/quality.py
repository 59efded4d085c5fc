"""Proposal quality of a backend (thesis Table 1): how well the best proposal fits each object.

For each ground-truth instance, the proposal with the highest IoU against it and that
proposal's precision, recall and F1; plus proposals per frame. (The proposer's seconds per
frame are a timing, logged by the masks stage outside every DVC output.)
"""

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from binpick.core.evaluation import METRICS, frame_pair_metrics
from binpick.core.frame import Frame, Instance
from binpick.proposals.cache import config_hash, load_frame_proposals
from binpick.proposals.records import MaskRecord

MIN_VISIBLE_FRACTION = 0.5  # instances counted in the headline figure (visible share of the silhouette)


@dataclass(frozen=True)
class BestProposal:
    """For one ground-truth instance: the proposal with the highest IoU and its metrics."""

    instance_id: int
    visible_fraction: float | None
    proposal_index: int  # -1 when the frame has no proposal
    iou: float
    precision: float
    recall: float
    f1: float


def best_proposal_per_instance(
    records: list[MaskRecord], instances: tuple[Instance, ...], defined: np.ndarray | None
) -> list[BestProposal]:
    """Proposal quality (thesis Table 1): per ground-truth instance, the best IoU any proposal
    reaches; on the pixels `defined` (H, W) bool only, where not None (`Frame.ground_truth_defined`)."""
    metrics = frame_pair_metrics(
        [r["segmentation"] for r in records], np.array([r["area"] for r in records]), instances, defined
    )
    best = []
    for g, instance in enumerate(instances):
        if len(records) == 0:
            best.append(BestProposal(instance.instance_id, instance.visible_fraction, -1, 0.0, 0.0, 0.0, 0.0))
            continue
        i = int(np.argmax(metrics.iou[:, g]))
        best.append(
            BestProposal(
                instance.instance_id,
                instance.visible_fraction,
                i,
                float(metrics.iou[i, g]),
                float(metrics.precision[i, g]),
                float(metrics.recall[i, g]),
                float(metrics.f1[i, g]),
            )
        )
    return best


def proposal_quality_tables(
    frame_ids: list[str], load_frame: Callable[[str], Frame], proposer_key: dict, cache_dir: Path
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per-instance and per-frame tables from the cached proposals of every frame.

    `proposer_key` is what the masks stage hashed (`binpick.proposals.runner.proposer_identity`).
    Raises DatasetError naming the cache file when a frame's proposals are missing, corrupt,
    or were made from other frame content or another proposer (run the masks stage).
    Frames without ground truth appear in the per-frame table only.
    """
    proposer_hash = config_hash(proposer_key)
    instance_rows, frame_rows = [], []
    for frame_id in tqdm(frame_ids, desc="proposal quality", unit="frame"):
        frame = load_frame(frame_id)
        cached = load_frame_proposals(cache_dir, frame, proposer_hash)
        frame_rows.append(
            {"frame_id": frame_id, "proposals": len(cached.records), "has_ground_truth": frame.has_ground_truth}
        )
        for best in best_proposal_per_instance(cached.records, frame.instances or (), frame.ground_truth_defined):
            instance_rows.append(
                {
                    "frame_id": frame_id,
                    "instance_id": best.instance_id,
                    "visible_fraction": best.visible_fraction,
                    "proposal_index": best.proposal_index,
                    "iou": best.iou,
                    "precision": best.precision,
                    "recall": best.recall,
                    "f1": best.f1,
                }
            )
    columns = ["frame_id", "instance_id", "visible_fraction", "proposal_index", *METRICS]
    return pd.DataFrame(instance_rows, columns=columns), pd.DataFrame(frame_rows)


def _means(rows: pd.DataFrame) -> dict:
    return {f"mean_best_{m}": (float(rows[m].mean()) if len(rows) else None) for m in METRICS}


def summarize(instances: pd.DataFrame, frames: pd.DataFrame, min_visible: float = MIN_VISIBLE_FRACTION) -> dict:
    """Headline figures: means over all instances and over those at least `min_visible` visible.

    Instances of unknown visible fraction count as visible (captures give no fractions).
    """
    visible = instances[instances["visible_fraction"].isna() | (instances["visible_fraction"] >= min_visible)]
    return {
        "frames": int(len(frames)),
        "frames_with_ground_truth": int(frames["has_ground_truth"].sum()) if len(frames) else 0,
        "instances": int(len(instances)),
        f"instances_visible_{min_visible:g}": int(len(visible)),
        "all_instances": _means(instances),
        f"visible_{min_visible:g}": _means(visible),
        "proposals_per_frame": _stats(frames["proposals"]) if len(frames) else None,
    }


def _stats(values: Iterable[float]) -> dict:
    array = np.asarray(list(values), dtype=np.float64)
    return {"mean": float(array.mean()), "min": float(array.min()), "max": float(array.max())}
