"""Bin-clearing episodes: pick from a synthetic bin until it is empty, one camera frame at a time.

An episode is one of the generator's scenes (`binpick.synth.generator.build_scene`, the same
pile as the dataset's scene of that index), cleared with one weight configuration:
1. Render the bin as the dataset's frames are rendered (`render_scene`: the scene's lighting,
   sensor noise of the bin's state, `frame_noise`) and answer the frame with the single-frame
   pick (`binpick.picking.picker.Picker`: the top `pick.top_k` candidates with their poses).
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

Frames computed once. The bin's state is a function of the scene and the picks that held a
body so far (`held`: a try that held nothing moves nothing, and pybullet is deterministic),
and so is its frame: the first frame's noise is the scene's random stream as the build
left it (the dataset's frame of the scene), a later frame's a stream seeded by the state
(`frame_noise`). What a frame costs (the render, the proposals and their features,
`Picker.analyse`, the proposals also apart for another pre-filter; the pick pose and
matched object of a mask) is kept in the store of
results computed once (`binpick.core.memo`) under that state (`state_key`), so that another
configuration, or this one after a weight edit, takes the frames it shares with an earlier
run from the store up to its first pick that differs, and renders and proposes only the
frames after it. The tries of a frame are kept under its state and the picks tried
(`episode_tries`): an episode that the store holds up to a state is replayed without
simulating anything, and the scene is built in the simulation only at the first frame or try
the store lacks, where the tries so far are simulated again in their order (`EpisodeBin`:
pybullet is deterministic, so the bin is then in the state its next frame shows). A whole
episode is kept too, under its first state and what decides every answer of it
(`episode_key`): a configuration whose weights and settings did not change reads it back at once.
"""

import functools
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pybullet as p
from pycocotools import mask as mask_utils
from tqdm import tqdm

from binpick.core.code import code_and_libraries_sha256
from binpick.core.config import EpisodesConfig, SynthConfig, TrialConfig
from binpick.core.frame import Frame
from binpick.core.memo import Memo, key_sha256
from binpick.picking.picker import FrameAnalysis, Pick, PickAnswer, Picker
from binpick.picking.pose import NoPose, PickPose, pick_pose, pose_settings
from binpick.proposals.records import decode_mask
from binpick.scoring.features import match_ground_truth
from binpick.synth.generator import LiveScene, build_scene, dataset_camera, render_scene, scene_frame, settle
from binpick.trial import ATTACHED, OUTCOMES
from binpick.trial.evaluation import trial_settings, world_pick
from binpick.trial.suction import SuctionPick, body_positions, release, try_pick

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
EPISODE_CODE = "binpick/trial/episodes.py"  # its import closure decides an episode's frames and answers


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


def state_key(synth: SynthConfig, scene: int, trial: TrialConfig, held: list[SuctionPick], code: str) -> dict:
    """What decides the bin's state (module docstring): the scene, the trial settings its picks
    ran with, the picks that held a body, in order, and the episode code (`code`, the SHA-256 of
    EPISODE_CODE's import closure)."""
    moves = [(pick.point_m, pick.approach) for pick in held]
    return {"synth": synth, "scene": scene, "trial": trial_settings(trial), "held": moves, "code": code}


def frame_noise(live: LiveScene, held: list[SuctionPick]) -> np.random.Generator:
    """The sensor noise of the bin's frame after the picks `held`: the scene's random stream as
    the build left it for the first frame (the dataset's frame of the scene), else a stream
    seeded by the generator's seed, the scene and the held picks' values (not by any setting or
    code: the same bin gives the same frame)."""
    if not held:
        return live.rng
    digest = key_sha256([(pick.point_m, pick.approach) for pick in held])
    words = [int(digest[i : i + 8], 16) for i in range(0, 64, 8)]
    return np.random.default_rng([live.config.seed, live.index, *words])


def frame_tries(
    camera_to_world: np.ndarray, picks: list[tuple[Pick, int]], attempts_left: int
) -> list[tuple[int, SuctionPick]]:
    """The picks (each with the ground-truth instance its mask matched) with a pose, in rank
    order, at most `attempts_left`: (rank, pick in the world frame) each, what a frame tries."""
    posed = [(pick, matched) for pick, matched in picks if pick.pose is not None][:attempts_left]
    return [
        (pick.rank, world_pick(camera_to_world, pick.pose.point_m, pick.pose.normal, matched))
        for pick, matched in posed
    ]


def try_frame(live: LiveScene, tries: list[tuple[int, SuctionPick]], cfg: TrialConfig) -> tuple[list[dict], int]:
    """Try `tries` (`frame_tries`) in order in the live scene (module docstring, step 2): rows
    `rank`, `outcome`, `attached_id`, `matched_id`, `objects_left` (after the try), one per
    attempt; and the index in `tries` of the one that held a body (-1: none did)."""
    bodies = live.segmentation_ids
    rested = body_positions(live.client, bodies)
    rows = []
    for index, (rank, suction) in enumerate(tries):
        outcome, attached, *_ = try_pick(live.client, bodies, rested, suction, cfg)
        release(live.client)
        if outcome in LIFTED:
            body = next(b for b, segmentation_id in bodies.items() if segmentation_id == attached)
            p.removeBody(body, physicsClientId=live.client)
            del bodies[body]
        row = {"rank": rank, "outcome": outcome, "attached_id": attached, "matched_id": suction.matched_id}
        rows.append({**row, "objects_left": len(bodies)})
        if outcome in ATTACHED:
            settle(live.client, list(bodies))
            return rows, index
    return rows, -1


class EpisodeBin:
    """An episode's bin, built in the simulation only when the store lacks something of it
    (module docstring): until then the tries the store answered are recorded, and `live()`
    builds the scene and simulates them again in their order."""

    def __init__(self, synth: SynthConfig, scene: int, trial: TrialConfig, memo: Memo) -> None:
        self.synth, self.scene, self.trial, self.memo = synth, scene, trial, memo
        self.camera_to_world = dataset_camera(synth).camera_to_world.matrix
        self._live: LiveScene | None = None
        self._replay: list[list[tuple[int, SuctionPick]]] = []  # the tries answered from the store, in order

    def live(self) -> LiveScene:
        """The scene in the simulation, in the state after every try so far."""
        if self._live is None:
            self._live = build_scene(self.synth, self.scene)
            for tries in self._replay:
                try_frame(self._live, tries, self.trial)
            self._replay.clear()
        return self._live

    def objects(self, code: str) -> int:
        """The objects the scene starts with."""
        key = {"synth": self.synth, "scene": self.scene, "code": code}
        return self.memo.get("episode_objects", key, lambda: len(self.live().segmentation_ids))

    def tries(self, state: dict, tries: list[tuple[int, SuctionPick]]) -> tuple[list[dict], int]:
        """`try_frame` of `tries` in the bin's state `state` (`state_key`), from the store when it has them."""
        simulated = False

        def simulate() -> tuple[list[dict], int]:
            nonlocal simulated
            simulated = True
            return try_frame(self.live(), tries, self.trial)

        result = self.memo.get("episode_tries", {"state": state, "tries": tries}, simulate)
        if not simulated:
            if self._live is None:
                self._replay.append(tries)
            else:
                try_frame(self._live, tries, self.trial)  # keep the live scene in the state its next frame shows
        return result

    def close(self) -> None:
        if self._live is not None:
            self._live.close()


def answer_frame(
    episode_bin: EpisodeBin, held: list[SuctionPick], bin_state: dict, picker: Picker
) -> tuple[PickAnswer, dict[int, int]]:
    """The pick's answer to the bin's frame after the picks `held` (its state `bin_state`,
    `state_key`), and the ground-truth instance matched by the mask of each pick of it; the frame
    is rendered only when the store lacks its analysis or a pose (module docstring)."""
    synth, memo = episode_bin.synth, episode_bin.memo
    state = {"state": bin_state, **picker.analysis_identity()}

    @functools.cache
    def frame() -> Frame:
        live = episode_bin.live()
        return scene_frame(live, render_scene(live, frame_noise(live, held))[0], f"{live.name}_{len(held):03d}")

    def analyse() -> FrameAnalysis:  # the proposals apart: another pre-filter shares them
        proposals = {"state": bin_state, **picker.proposer_identity()}
        return picker.analyse(frame(), memo.get("episode_proposals", proposals, lambda: picker.propose(frame())))

    analysis = memo.get("episode_analysis", state, analyse)
    pick_settings = pose_settings(picker.config.pick)
    matched: dict[int, int] = {}

    def pose_of(mask_id: int) -> PickPose | NoPose:
        def compute() -> tuple[PickPose | NoPose, int]:
            mask = decode_mask(analysis.records[mask_id])
            return pick_pose(frame(), mask, picker.config.pick), matched_instance(frame(), mask)

        pose, matched[mask_id] = memo.get("episode_pose", {**state, "mask_id": mask_id, "pick": pick_settings}, compute)
        return pose

    return picker.rank(analysis, (synth.height, synth.width), pose_of), matched


def run_episode(
    synth: SynthConfig, scene: int, picker: Picker, cfg: EpisodesConfig, trial: TrialConfig, memo: Memo
) -> EpisodeResult:
    """Clear the generator's scene `scene` with `picker`'s configuration (module docstring)."""
    episode_bin, code = EpisodeBin(synth, scene, trial, memo), code_and_libraries_sha256(EPISODE_CODE)
    try:
        objects = left = episode_bin.objects(code)
        limit = math.ceil(cfg.attempts_per_object * objects)
        attempts, end, held = [], "cleared", []
        while left:
            if len(attempts) >= limit:
                end = "attempt_limit"
                break
            state = state_key(synth, scene, trial, held, code)
            answer, matched = answer_frame(episode_bin, held, state, picker)
            if answer.chosen is None:
                end = "nothing_to_pick"
                break
            picks = [(pick, matched[pick.mask_id]) for pick in answer.picks]
            tries = frame_tries(episode_bin.camera_to_world, picks, limit - len(attempts))
            rows, holding = episode_bin.tries(state, tries)
            for row in rows:
                attempts.append({"scene": scene, "attempt": len(attempts) + 1, "frame": len(held), **row})
            left = rows[-1]["objects_left"] if rows else left
            if holding < 0:
                if len(attempts) < limit:
                    end = "no_candidate_held"
                    break
            else:
                held.append(tries[holding][1])
        return EpisodeResult(
            attempts,
            {"scene": scene, "objects": objects, "cleared": objects - left, "attempts": len(attempts), "end": end},
        )
    finally:
        episode_bin.close()


def episode_key(synth: SynthConfig, scene: int, picker: Picker, cfg: EpisodesConfig, trial: TrialConfig) -> dict:
    """What decides a whole episode (`run_episode`): the bin's first state (`state_key`), the
    attempt limit and what decides each of its answers (`Picker.answer_identity`)."""
    first = state_key(synth, scene, trial, [], code_and_libraries_sha256(EPISODE_CODE))
    return {**first, "attempts_per_object": cfg.attempts_per_object, **picker.answer_identity()}


def run_episodes(
    synth: SynthConfig, picker: Picker, cfg: EpisodesConfig, trial: TrialConfig, memo: Memo
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(attempts, episodes) tables (ATTEMPT_COLUMNS, EPISODE_COLUMNS) of `picker`'s configuration
    on the generator's scenes 0 .. cfg.scenes - 1."""
    attempts, episodes = [], []
    name = picker.summary["weights_name"]
    for scene in tqdm(range(cfg.scenes), desc=f"bin-clearing episodes ({name})", unit="scene"):
        compute = functools.partial(run_episode, synth, scene, picker, cfg, trial, memo)
        result = memo.get("episode", episode_key(synth, scene, picker, cfg, trial), compute)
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
