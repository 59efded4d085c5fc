"""Bin-clearing episodes on small generator scenes: what is lifted leaves the bin, the scene is
rendered again, and an episode ends for the reason it reports."""

import dataclasses
import importlib.util
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import binpick.trial.episodes
from binpick.core.compose import compose_conf, to_config
from binpick.core.frame import Frame
from binpick.core.memo import Memo
from binpick.core.paths import episode_paths
from binpick.picking.picker import FrameAnalysis, Pick, PickAnswer, Picker
from binpick.picking.pose import NoPose, PickPose
from binpick.proposals.records import decode_mask, make_record
from binpick.report.tables import bin_clearing_table
from binpick.scoring.features import frame_entry
from binpick.synth.generator import build_scene, render_scene, scene_frame
from binpick.trial import ATTACHED
from binpick.trial.episodes import END_REASONS, LIFTED, episode_summary, run_episode, run_episodes
from tests.conftest import PROJECT, composed

CONFIG = composed("synth.min_bricks=3", "synth.max_bricks=3")


def picker(name: str) -> Picker:
    return Picker(dataclasses.replace(CONFIG, weights=CONFIG.configurations[name]), name)


FINAL = picker("final")


class FloorPicker:
    """The Picker's interface answering every frame with picks on the bin floor beside the bricks
    (a proposer that sees no object): strips of floor along the bottom of the image, in order."""

    config = CONFIG

    def __init__(self, top_k: int) -> None:
        self.top_k = top_k

    def proposer_identity(self) -> dict:
        return {"floor_strips": self.top_k}

    def analysis_identity(self) -> dict:
        return self.proposer_identity()

    def propose(self, frame: Frame) -> list:
        records = []
        for strip in range(1, self.top_k + 1):
            mask = np.zeros(frame.shape, dtype=bool)
            mask[440:470, 60 * strip : 60 * strip + 40] = True
            records.append(make_record(mask, 1.0, 1.0, [], [0, 0, frame.shape[1], frame.shape[0]], "floor"))
        return records

    def analyse(self, frame: Frame, records: list | None = None) -> FrameAnalysis:
        records = self.propose(frame) if records is None else records
        return FrameAnalysis(frame_entry(frame, len(records), 0), records, pd.DataFrame(), {})

    def rank(
        self, analysis: FrameAnalysis, image_size: tuple[int, int], pose_of: Callable[[int], PickPose | NoPose]
    ) -> PickAnswer:
        picks = []
        for mask_id, record in enumerate(analysis.records):
            pose = pose_of(mask_id)
            assert isinstance(pose, PickPose)
            picks.append(Pick(mask_id + 1, mask_id, decode_mask(record), record["bbox"], 0.0, {}, {}, pose, None))
        return PickAnswer(analysis.frame_entry["frame_id"], image_size, picks, len(picks), len(picks), {})


@pytest.fixture(scope="module")
def episode(tmp_path_factory: pytest.TempPathFactory):
    return run_episode(CONFIG.synth, 0, FINAL, CONFIG.episodes, CONFIG.trial, Memo(tmp_path_factory.mktemp("memo")))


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


def test_an_episode_is_deterministic(episode, tmp_path: Path) -> None:
    assert run_episode(CONFIG.synth, 0, FINAL, CONFIG.episodes, CONFIG.trial, Memo(tmp_path)) == episode


def test_episodes_from_the_store_are_the_episodes_computed_afresh(tmp_path: Path, monkeypatch) -> None:
    """Another configuration on the frames an earlier one left in the store, and the same one
    again, give what they give on an empty store; the same configuration again renders nothing."""
    shared = Memo(tmp_path / "shared")
    for name in ("final", "depth_only"):
        for scene in (0, 1):
            alone = run_episode(CONFIG.synth, scene, picker(name), CONFIG.episodes, CONFIG.trial, Memo(tmp_path / name))
            assert run_episode(CONFIG.synth, scene, picker(name), CONFIG.episodes, CONFIG.trial, shared) == alone
    assert shared.hits["episode_analysis"] >= 2  # depth_only began on the first frames final left
    other_filter = dataclasses.replace(
        FINAL.config, filter=dataclasses.replace(FINAL.config.filter, stability_score_above=0.5)
    )
    alone = run_episode(
        CONFIG.synth, 0, Picker(other_filter, "final"), CONFIG.episodes, CONFIG.trial, Memo(tmp_path / "f")
    )
    assert run_episode(CONFIG.synth, 0, Picker(other_filter, "final"), CONFIG.episodes, CONFIG.trial, shared) == alone
    assert shared.hits["episode_proposals"] >= 1  # another pre-filter proposes nothing again
    monkeypatch.setattr(binpick.trial.episodes, "render_scene", lambda *_: pytest.fail("rendered a stored frame"))
    again = Memo(tmp_path / "shared")
    run_episode(CONFIG.synth, 0, FINAL, CONFIG.episodes, CONFIG.trial, again)
    assert again.hits["episode_analysis"] >= 1 and not again.misses


def test_a_whole_episode_is_read_back_while_its_answers_hold_and_run_again_when_the_weights_change(
    tmp_path: Path, monkeypatch
) -> None:
    """What the score stage does for every configuration of `episodes.configurations` on each
    weight edit: an unchanged configuration reads its episodes back in one store read each."""
    one_scene = dataclasses.replace(CONFIG.episodes, scenes=1)
    first = run_episodes(CONFIG.synth, FINAL, one_scene, CONFIG.trial, Memo(tmp_path))
    with monkeypatch.context() as patched:
        patched.setattr(binpick.trial.episodes, "run_episode", lambda *_: pytest.fail("ran a stored episode"))
        again = Memo(tmp_path)
        for frame, stored in zip(first, run_episodes(CONFIG.synth, FINAL, one_scene, CONFIG.trial, again)):
            pd.testing.assert_frame_equal(stored, frame)
        assert again.hits == {"episode": 1} and not again.misses
    weights = dataclasses.replace(FINAL.config.weights, border=FINAL.config.weights.border + 1)
    heavier = Picker(dataclasses.replace(FINAL.config, weights=weights), "final")
    changed = Memo(tmp_path)
    run_episodes(CONFIG.synth, heavier, one_scene, CONFIG.trial, changed)
    assert changed.misses["episode"] == 1 and changed.hits["episode_analysis"] >= 1  # its first frame is stored


def test_the_first_frame_is_the_datasets_and_a_later_one_has_noise_of_its_state() -> None:
    """The first frame of an episode draws the dataset frame's noise; the frame of a later state its own."""
    from binpick.trial.episodes import frame_noise
    from binpick.trial.suction import SuctionPick

    held = [SuctionPick(np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.0, -1.0]), 1)]
    live = build_scene(CONFIG.synth, 0)
    try:
        assert frame_noise(live, []) is live.rng
        first, second = frame_noise(live, held).standard_normal(4), frame_noise(live, held).standard_normal(4)
        other = frame_noise(live, [dataclasses.replace(held[0], point_m=np.array([0.0, 0.01, 0.1]))])
        assert np.array_equal(first, second) and not np.array_equal(first, other.standard_normal(4))
    finally:
        live.close()


def test_the_next_frame_shows_the_bin_without_the_lifted_brick(episode) -> None:
    live = build_scene(CONFIG.synth, 0)
    try:
        first = scene_frame(live, render_scene(live, live.rng)[0], "first")
        body = next(iter(live.segmentation_ids))
        gone = live.segmentation_ids.pop(body)
        import pybullet as p

        p.removeBody(body, physicsClientId=live.client)
        second = scene_frame(live, render_scene(live, live.rng)[0], "second")
    finally:
        live.close()
    assert gone in {i.instance_id for i in first.instances} and gone not in {i.instance_id for i in second.instances}
    assert not np.array_equal(first.depth_m, second.depth_m, equal_nan=True)


def test_picks_that_touch_nothing_fall_back_then_end_the_episode(tmp_path: Path) -> None:
    result = run_episode(CONFIG.synth, 0, FloorPicker(4), CONFIG.episodes, CONFIG.trial, Memo(tmp_path))
    assert [a["outcome"] for a in result.attempts] == ["no_contact"] * 4 and [a["rank"] for a in result.attempts] == [
        1,
        2,
        3,
        4,
    ]
    assert result.episode == {"scene": 0, "objects": 3, "cleared": 0, "attempts": 4, "end": "no_candidate_held"}


def test_the_attempt_limit_ends_an_episode(tmp_path: Path) -> None:
    cfg = dataclasses.replace(CONFIG.episodes, attempts_per_object=1.0)  # 3 attempts for 3 bricks
    result = run_episode(CONFIG.synth, 0, FloorPicker(5), cfg, CONFIG.trial, Memo(tmp_path))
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


def test_the_score_stage_runs_no_episode_with_an_area_term_that_reads_the_ground_truth(
    tmp_path: Path, monkeypatch
) -> None:
    """A sweep's `area=gt_relative` point: the stage says why in the summary the report reads, and
    the experiment goes on (it used to fail on the features' missing ground-truth area)."""
    spec = importlib.util.spec_from_file_location("score_stage", PROJECT / "stages" / "score.py")
    score_stage = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(score_stage)
    monkeypatch.chdir(tmp_path)
    config = to_config(compose_conf(["area=gt_relative"], conf_dir=PROJECT / "conf"))
    monkeypatch.setenv("BINPICK_CACHE_DIR", str(tmp_path / "memo"))  # the stage's store
    score_stage.bin_clearing(config)
    kept = {p.parent.parent.name for p in (tmp_path / "memo").rglob("*.pickle")}
    assert kept <= {"import_statements", "distribution_providers", "library_versions"}  # code identities only:
    # nothing was rendered, proposed or simulated
    for name in config.episodes.configurations:
        attempts_csv, episodes_csv, metrics_json = episode_paths("geometric", name)
        summary = json.loads((tmp_path / metrics_json).read_text())
        assert list(summary) == ["not_run"] and "gt_relative" in summary["not_run"]
        assert not (tmp_path / attempts_csv).exists() and not (tmp_path / episodes_csv).exists()
    assert bin_clearing_table({"final": summary}).loc[0, "main_failure"].startswith("not run: area.mode=gt_relative")
