"""The single-frame pick: propose, score and pose the top candidates of one frame.

`Picker` holds a configuration and its proposer (built once, so a robot cell pays for
loading SAM once) and answers one `Frame` at a time with a `PickAnswer`: the top-k
candidates by the thesis's score (lowest penalty first), each with its terms and its pick
pose (`binpick.picking.pose`), so that a cell can fall back to the next candidate when the
first is unreachable. A frame with no candidate, or no candidate with a pose, is a valid
answer: `chosen` is None and `reason` says why.
"""

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from binpick.core.compose import CONF_DIR, compose_conf, to_config
from binpick.core.config import Config, FilterConfig
from binpick.core.frame import Frame
from binpick.picking.pose import NoPose, PickPose, pick_pose
from binpick.proposals.identity import proposer_identity
from binpick.proposals.records import MaskRecord, decode_mask
from binpick.proposals.runner import build_proposer
from binpick.scoring.features import frame_entry, frame_features
from binpick.scoring.scorer import WEIGHT_NAMES, candidates, passes_prefilter, ranked_candidates, weight_vector

PROJECT_CONF_DIR = Path(__file__).resolve().parents[2] / CONF_DIR  # the project's conf/, whatever the working directory


@dataclass(frozen=True)
class Pick:
    """One ranked candidate: its mask, score (lower is better), terms and pick pose."""

    rank: int  # 1 = best
    mask_id: int  # index of the mask in the frame's proposals
    mask: np.ndarray  # (H, W) bool
    bbox_xywh: list[float]  # pixels
    score: float  # the weighted sum of the terms
    terms: dict[str, float]  # WEIGHT_NAMES -> the unweighted term
    weighted: dict[str, float]  # WEIGHT_NAMES -> weight * term
    pose: PickPose | None
    no_pose_reason: str | None  # why `pose` is None


@dataclass(frozen=True)
class PickAnswer:
    """What a pick of one frame answers (`binpick.picking.answer` writes it as JSON)."""

    frame_id: str
    image_size: tuple[int, int]  # (H, W) pixels
    picks: list[Pick]  # ranked, at most top_k
    proposals: int  # masks the proposer made
    candidates: int  # of those, the candidates (valid depth, through the pre-filter)
    configuration: dict  # the weights, proposer, pre-filter, area mode and pick settings used
    timings_s: dict[str, float] = field(default_factory=dict)  # stage -> wall seconds

    @property
    def chosen(self) -> Pick | None:
        """The best-ranked pick with a pose (None: nothing to pick)."""
        return next((p for p in self.picks if p.pose is not None), None)

    @property
    def reason(self) -> str | None:
        """Why there is nothing to pick; None when `chosen` exists."""
        if self.chosen is not None:
            return None
        if self.proposals == 0:
            return "nothing to pick: the proposer found no mask"
        if not self.picks:
            return (
                f"nothing to pick: none of the {self.proposals} masks is a candidate (each needs valid depth "
                f"and must pass the pre-filter {self.configuration['filter']})"
            )
        return (
            "nothing to pick: no candidate has a pick pose ("
            + "; ".join(f"rank {p.rank}: {p.no_pose_reason}" for p in self.picks)
            + ")"
        )


def pick_config(weights: str = "final", proposals: str = "geometric", overrides: Sequence[str] = ()) -> Config:
    """The configuration of a single-frame pick: conf/score.yaml with `weights`, `proposals`
    (config group names) and further Hydra `overrides` (e.g. `pick.top_k=3`)."""
    return to_config(
        compose_conf(
            [f"weights={weights}", f"proposals={proposals}", *overrides], config_name="score", conf_dir=PROJECT_CONF_DIR
        )
    )


def configuration_summary(config: Config, weights_name: str) -> dict:
    f: FilterConfig = config.filter
    return {
        "weights_name": weights_name,
        "weights": {n: float(getattr(config.weights, n)) for n in WEIGHT_NAMES},
        "proposals": config.proposals.backend,
        "area": config.area.mode,
        "filter": {"predicted_iou_above": f.predicted_iou_above, "stability_score_above": f.stability_score_above},
        "pick": {
            "disc_radius_mm": config.pick.disc_radius_mm,
            "min_plane_points": config.pick.min_plane_points,
            "top_k": config.pick.top_k,
        },
    }


@dataclass(frozen=True)
class FrameAnalysis:
    """What the pick of a frame computes before its weights: the proposals and the features of
    those through the pre-filter (its `mask_id` the index in `records`). A function of the frame,
    the proposer and the pre-filter (`Picker.analysis_identity`), shared by every weight configuration."""

    frame_entry: dict  # binpick.scoring.features.frame_entry of the frame
    records: list[MaskRecord]
    features: pd.DataFrame
    timings_s: dict[str, float]  # proposals, features: wall seconds


class Picker:
    """Answers frames with a fixed configuration (`pick_config`); the proposer is built once.

    A frame's answer is its analysis (`analyse`, weight-free), then the ranking of its
    candidates by the weights and the poses of the top ones (`rank`)."""

    def __init__(self, config: Config, weights_name: str) -> None:
        if config.weights is None:
            raise ValueError("the configuration selects no weights (weights=<name>, conf/weights/)")
        self.config = config
        self.weights = weight_vector(config.weights)
        self.summary = configuration_summary(config, weights_name)
        self.propose = build_proposer(config.proposals)

    @functools.cached_property
    def _proposer_identity(self) -> dict:
        return proposer_identity(self.config.proposals)  # hashed once: the proposer does not change

    def proposer_identity(self) -> dict:
        """What decides the proposals of a frame besides the frame (`binpick.proposals.identity`)."""
        return {"proposer": self._proposer_identity}

    def analysis_identity(self) -> dict:
        """What decides `analyse`'s output besides the frame: the proposer and the pre-filter."""
        return {**self.proposer_identity(), "filter": asdict(self.config.filter)}

    def answer_identity(self) -> dict:
        """What decides a frame's answer besides the frame: the analysis, the area term, the
        weights and the pick settings (`pick.top_k` and the pose's)."""
        area, pick = asdict(self.config.area), asdict(self.config.pick)
        return {**self.analysis_identity(), "area": area, "weights": self.weights, "pick": pick}

    def analyse(self, frame: Frame, records: list[MaskRecord] | None = None) -> FrameAnalysis:
        """The frame's analysis; `records`: its proposals when they are known (else proposed here)."""
        start = time.perf_counter()
        records = self.propose(frame) if records is None else records
        proposed = time.perf_counter()
        # Only the masks through the pre-filter can be candidates: the others' features are not needed.
        kept = np.nonzero(
            passes_prefilter(
                np.array([r["predicted_iou"] for r in records], dtype=np.float64),
                np.array([r["stability_score"] for r in records], dtype=np.float64),
                self.config.filter,
            )
        )[0]
        table, zero_area = frame_features(frame, [records[i] for i in kept], math.nan)
        table["mask_id"] = kept[table["mask_id"].to_numpy(dtype=np.int64)]  # the index in `records`
        timings = {"proposals": proposed - start, "features": time.perf_counter() - proposed}
        return FrameAnalysis(frame_entry(frame, len(records), zero_area), records, table, timings)

    def rank(
        self, analysis: FrameAnalysis, image_size: tuple[int, int], pose_of: Callable[[int], PickPose | NoPose]
    ) -> PickAnswer:
        """The answer from a frame's analysis: its candidates ranked by the weights, and the pick
        pose of each of the top `pick.top_k` (`pose_of(mask_id)`)."""
        start = time.perf_counter()
        frame_id, records = analysis.frame_entry["frame_id"], analysis.records
        c = candidates(analysis.features, [analysis.frame_entry], self.config.filter, self.config.area)
        ranked = ranked_candidates(c, frame_id, self.weights, self.config.pick.top_k)
        timings = {**analysis.timings_s, "score": time.perf_counter() - start}
        picks = []
        for _, row in ranked.iterrows():
            mask_id = int(row["mask_id"])
            terms = c.terms[int(np.nonzero(c.mask_id == mask_id)[0][0])]
            pose = pose_of(mask_id)
            picks.append(
                Pick(
                    int(row["rank"]),
                    mask_id,
                    decode_mask(records[mask_id]),
                    [float(x) for x in records[mask_id]["bbox"]],
                    float(row["score"]),
                    dict(zip(WEIGHT_NAMES, map(float, terms))),
                    {n: float(row[f"{n}_weighted"]) for n in WEIGHT_NAMES},
                    pose if isinstance(pose, PickPose) else None,
                    pose.reason if isinstance(pose, NoPose) else None,
                )
            )
        timings["pose"] = time.perf_counter() - start - timings["score"]
        return PickAnswer(frame_id, image_size, picks, len(records), len(c.mask_id), self.summary, timings)

    def __call__(self, frame: Frame) -> PickAnswer:
        analysis = self.analyse(frame)

        def pose_of(mask_id: int) -> PickPose | NoPose:
            return pick_pose(frame, decode_mask(analysis.records[mask_id]), self.config.pick)

        return self.rank(analysis, frame.shape, pose_of)


def pick(
    frame: Frame, weights: str = "final", proposals: str = "geometric", top_k: int = 5, overrides: Sequence[str] = ()
) -> PickAnswer:
    """Pick from one frame: the top-k candidates with their poses (`PickAnswer.chosen` is the pick).

    A one-off call composes the configuration and builds the proposer each time; a cell that
    picks repeatedly keeps a `Picker(pick_config(...), weights)`.
    """
    return Picker(pick_config(weights, proposals, [f"pick.top_k={top_k}", *overrides]), weights)(frame)
