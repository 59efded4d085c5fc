"""Bin-clearing episodes on small generator scenes: what is lifted leaves the bin, the scene is
rendered again, and an episode ends for the reason it reports."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from binpick.picking.picker import Pick, PickAnswer, Picker
from binpick.picking.pose import PickPose, pick_pose
from binpick.synth.generator import build_scene, render_scene, scene_frame
from binpick.trial import ATTACHED
from binpick.trial.episodes import END_REASONS, LIFTED, episode_summary, run_episode
from tests.conftest import composed

CONFIG = composed("synth.min_bricks=3", "synth.max_bricks=3")
FINAL = Picker(dataclasses.replace(CONFIG, weights=CONFIG.configurations["final"]), "final")


class FloorPicker:
    """Answers every frame with picks on the bin floor beside the bricks (a proposer that sees no object)."""

    def __init__(self, top_k: int) -> None:
        self.top_k = top_k

    def __call__(self, frame) -> PickAnswer:
        floor = np.zeros(frame.shape, dtype=bool)
        picks = []
        for rank in range(1, self.top_k + 1):
            mask = floor.copy()
            mask[440:470, 60 * rank : 60 * rank + 40] = True  # strips of floor along the bottom of the image
            pose = pick_pose(frame, mask, CONFIG.pick)
            assert isinstance(pose, PickPose)
            picks.append(Pick(rank, rank, mask, [0.0, 0.0, 1.0, 1.0], 0.0, {}, {}, pose, None))
        return PickAnswer(frame.frame_id, frame.shape, picks, self.top_k, self.top_k, {})


@pytest.fixture(scope="module")
def episode():
    return run_episode(CONFIG.synth, 0, FINAL, CONFIG.episodes, CONFIG.trial)


def test_an_episode_removes_what_it_lifts_and_counts_every_attempt(episode) -> None:
    attempts = pd.DataFrame(episode.attempts)
    assert episode.episode["objects"] == 3 and episode.episode["end"] in END_REASONS
    assert episode.episode["cleared"] == int(attempts["outcome"].isin(LIFTED).sum())
    assert (
        list(attempts["attempt"])
        == list(range(1, len(attempts) + 1))
        == list(range(1, episode.episode["attempts"] + 1))
    )
    left = 3 - attempts["outcome"].isin(LIFTED).cumsum()
    assert list(attempts["objects_left"]) == list(left)
    assert (episode.episode["end"] == "cleared") == (episode.episode["cleared"] == 3)
    held = attempts[attempts["outcome"].isin(ATTACHED)]
    assert held["frame"].is_unique  # the bin is rendered again after every try that held a body
    lifted = attempts[attempts["outcome"].isin(LIFTED)]["attached_id"]
    assert len(lifted) >= 1 and lifted.is_unique  # a lifted brick is gone: it is never held again


def test_an_episode_is_deterministic(episode) -> None:
    assert run_episode(CONFIG.synth, 0, FINAL, CONFIG.episodes, CONFIG.trial) == episode


def test_the_next_frame_shows_the_bin_without_the_lifted_brick(episode) -> None:
    live = build_scene(CONFIG.synth, 0)
    try:
        first = scene_frame(live, render_scene(live)[0], "first")
        body = next(iter(live.segmentation_ids))
        gone = live.segmentation_ids.pop(body)
        import pybullet as p

        p.removeBody(body, physicsClientId=live.client)
        second = scene_frame(live, render_scene(live)[0], "second")
    finally:
        live.close()
    assert gone in {i.instance_id for i in first.instances} and gone not in {i.instance_id for i in second.instances}
    assert not np.array_equal(first.depth_m, second.depth_m, equal_nan=True)


def test_picks_that_touch_nothing_fall_back_then_end_the_episode() -> None:
    result = run_episode(CONFIG.synth, 0, FloorPicker(4), CONFIG.episodes, CONFIG.trial)
    assert [a["outcome"] for a in result.attempts] == ["no_contact"] * 4 and [a["rank"] for a in result.attempts] == [
        1,
        2,
        3,
        4,
    ]
    assert result.episode == {"scene": 0, "objects": 3, "cleared": 0, "attempts": 4, "end": "no_candidate_held"}


def test_the_attempt_limit_ends_an_episode() -> None:
    cfg = dataclasses.replace(CONFIG.episodes, attempts_per_object=1.0)  # 3 attempts for 3 bricks
    result = run_episode(CONFIG.synth, 0, FloorPicker(5), cfg, CONFIG.trial)
    assert len(result.attempts) == 3 and result.episode["end"] == "attempt_limit"


def test_the_summary_counts_objects_attempts_outcomes_and_ends() -> None:
    attempts = pd.DataFrame(
        {"configuration": ["a"] * 4 + ["b"], "outcome": ["success", "no_seal", "wrong_object", "success", "no_contact"]}
    )
    episodes = pd.DataFrame(
        {
            "configuration": ["a", "a", "b"],
            "objects": [2, 3, 4],
            "cleared": [2, 1, 0],
            "end": ["cleared", "attempt_limit", "no_candidate_held"],
        }
    )
    summary = episode_summary(attempts, episodes)
    assert summary["a"]["cleared_share"] == pytest.approx(3 / 5) and summary["a"][
        "attempts_per_object"
    ] == pytest.approx(4 / 3)
    assert summary["a"]["outcomes"]["success"] == 2 and summary["a"]["outcomes"]["no_seal"] == 1
    assert summary["a"]["ends"] == {"cleared": 1, "attempt_limit": 1, "nothing_to_pick": 0, "no_candidate_held": 0}
    assert summary["b"]["attempts_per_object"] is None and summary["b"]["cleared_share"] == 0.0
