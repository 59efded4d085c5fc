"""Bin-clearing episodes: pick from a synthetic bin until it is empty, one camera frame at a time.

An episode is one of the generator's scenes (`binpick.synth.generator.build_scene`, the same
pile as the dataset's scene of that index), cleared with one weight configuration:
1. Render the bin as the dataset's frames are rendered (`render_scene`: the scene's lighting,
   fresh sensor noise per frame) and answer the frame with the single-frame pick
   (`binpick.picking.picker.Picker`: the top `pick.top_k` candidates with their poses).
2. Try the ranked candidates with a pose in order, in the live simulation (the trial's cup,
   `binpick.trial.suction.try_pick`, from the positions the bodies rest at). A try that
   changes nothing (`no_contact`, `no_seal`) falls back to the next candidate of the same
   frame; a try where the cup held a body (`binpick.trial.ATTACHED`) ends the frame: a
   lifted body (`LIFTED`) leaves the bin, the cup lets go of a body it could not lift, the
   rest settles and the bin is rendered again.
3. The episode ends when the bin is empty (`cleared`), when `ceil(attempts_per_object *
   bricks)` attempts were made (`attempt_limit`), when a frame has no candidate with a pose
   (`nothing_to_pick`) or when every candidate of a frame failed without touching anything
   (`no_candidate_held`).
Each try is one attempt; a lifted body counts as cleared whichever object it is (a
`wrong_object` lift empties the bin too; the outcome still says that the mask's object was
another). Deterministic for a given input.
"""

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pybullet as p
from pycocotools import mask as mask_utils
from tqdm import tqdm

from binpick.core.config import EpisodesConfig, SynthConfig, TrialConfig
from binpick.core.frame import Frame
from binpick.picking.picker import Pick, Picker
from binpick.scoring.features import match_ground_truth
from binpick.synth.generator import LiveScene, build_scene, render_scene, scene_frame, settle
from binpick.trial import ATTACHED, OUTCOMES
from binpick.trial.evaluation import world_pick
from binpick.trial.suction import body_positions, release, try_pick

LIFTED = ("success", "wrong_object", "dragged_others")  # outcomes whose body left the bin on the cup
END_REASONS = ("cleared", "attempt_limit", "nothing_to_pick", "no_candidate_held")
ATTEMPT_COLUMNS = [
    "configuration",
    "scene",
    "attempt",
    "frame",
    "rank",
    "outcome",
    "attached_id",
    "matched_id",
    "objects_left",
]
EPISODE_COLUMNS = ["configuration", "scene", "objects", "cleared", "attempts", "end"]


@dataclass(frozen=True)
class EpisodeResult:
    """One episode: its attempts (rows of ATTEMPT_COLUMNS) and how it ended (a row of EPISODE_COLUMNS)."""

    attempts: list[dict]
    episode: dict


def matched_instance(frame: Frame, mask: np.ndarray) -> int:
    """The ground-truth instance of highest IoU with `mask` (H, W) bool (-1: it overlaps none),
    as the features stage matches proposals."""
    rle = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
    return int(
        match_ground_truth([rle], np.array([mask.sum()]), frame.instances, frame.ground_truth_defined)[
            "gt_instance_id"
        ][0]
    )


def try_frame(live: LiveScene, frame: Frame, picks: list[Pick], attempts_left: int, cfg: TrialConfig) -> list[dict]:
    """Try the picks with a pose in rank order (module docstring, step 2); rows `rank`,
    `outcome`, `attached_id`, `matched_id`, `objects_left` (after the try), one per attempt, at
    most `attempts_left`."""
    bodies = live.segmentation_ids
    rested = body_positions(live.client, bodies)
    rows = []
    for pick in [pick for pick in picks if pick.pose is not None][:attempts_left]:
        matched = matched_instance(frame, pick.mask)
        suction = world_pick(frame, pick.pose.point_m, pick.pose.normal, pick.pose.flatness_mm, matched)
        outcome, attached, *_ = try_pick(live.client, bodies, rested, suction, cfg)
        release(live.client)
        if outcome in LIFTED:
            body = next(b for b, segmentation_id in bodies.items() if segmentation_id == attached)
            p.removeBody(body, physicsClientId=live.client)
            del bodies[body]
        rows.append(
            {
                "rank": pick.rank,
                "outcome": outcome,
                "attached_id": attached,
                "matched_id": matched,
                "objects_left": len(bodies),
            }
        )
        if outcome in ATTACHED:
            settle(live.client, list(bodies))
            break
    return rows


def run_episode(
    synth: SynthConfig, scene: int, picker: Picker, cfg: EpisodesConfig, trial: TrialConfig
) -> EpisodeResult:
    """Clear the generator's scene `scene` with `picker`'s configuration (module docstring)."""
    live = build_scene(synth, scene)
    try:
        objects = len(live.segmentation_ids)
        limit = math.ceil(cfg.attempts_per_object * objects)
        attempts, end, frame_index = [], "cleared", 0
        while live.segmentation_ids:
            if len(attempts) >= limit:
                end = "attempt_limit"
                break
            frame = scene_frame(live, render_scene(live)[0], f"{live.name}_{frame_index:03d}")
            answer = picker(frame)
            if answer.chosen is None:
                end = "nothing_to_pick"
                break
            rows = try_frame(live, frame, answer.picks, limit - len(attempts), trial)
            for row in rows:
                attempts.append({"scene": scene, "attempt": len(attempts) + 1, "frame": frame_index, **row})
            if not any(r["outcome"] in ATTACHED for r in rows) and len(attempts) < limit:
                end = "no_candidate_held"
                break
            frame_index += 1
        cleared = objects - len(live.segmentation_ids)
        return EpisodeResult(
            attempts, {"scene": scene, "objects": objects, "cleared": cleared, "attempts": len(attempts), "end": end}
        )
    finally:
        live.close()


def run_episodes(
    synth: SynthConfig, picker: Picker, cfg: EpisodesConfig, trial: TrialConfig
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(attempts, episodes) tables (ATTEMPT_COLUMNS, EPISODE_COLUMNS) of `picker`'s configuration
    on the generator's scenes 0 .. cfg.scenes - 1."""
    attempts, episodes = [], []
    name = picker.summary["weights_name"]
    for scene in tqdm(range(cfg.scenes), desc=f"bin-clearing episodes ({name})", unit="scene"):
        result = run_episode(synth, scene, picker, cfg, trial)
        attempts += [{"configuration": name, **row} for row in result.attempts]
        episodes.append({"configuration": name, **result.episode})
    return (
        pd.DataFrame(attempts).reindex(columns=ATTEMPT_COLUMNS),
        pd.DataFrame(episodes).reindex(columns=EPISODE_COLUMNS),
    )


def episode_summary(attempts: pd.DataFrame, episodes: pd.DataFrame) -> dict:
    """Per configuration: objects, the share cleared, attempts per object (attempts over the
    objects it cleared; None when it cleared none), the count of each attempt outcome and of
    each way an episode ended (zeros included)."""
    summary = {}
    for name, rows in episodes.groupby("configuration", sort=False):
        tries = attempts[attempts["configuration"] == name]
        objects, cleared = int(rows["objects"].sum()), int(rows["cleared"].sum())
        summary[name] = {
            "episodes": len(rows),
            "objects": objects,
            "cleared": cleared,
            "cleared_share": cleared / objects if objects else None,
            "attempts": len(tries),
            "attempts_per_object": len(tries) / cleared if cleared else None,
            "outcomes": {k: int((tries["outcome"] == k).sum()) for k in OUTCOMES},
            "ends": {k: int((rows["end"] == k).sum()) for k in END_REASONS},
        }
    return summary
