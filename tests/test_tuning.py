"""Tuning on folds of scenes: the split, the objective, the search, the cross-validated choices,
the stage, and the configs."""

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from binpick.core.config import ConfigValueError, TuneConfig
from binpick.core.paths import TABLES, features_path, tune_paths
from binpick.proposals.cache import config_hash
from binpick.proposals.identity import proposer_identity
from binpick.report.tables import tuning_section
from binpick.scoring.features import write_features
from binpick.scoring.scorer import WEIGHT_NAMES, best_rows, candidates, per_frame_table
from binpick.scoring.tuning import (
    cross_validate,
    cross_validated_per_frame,
    cross_validated_rows,
    scene_folds,
    tune_weights,
    tuning_objective,
)
from tests.conftest import PROJECT, composed, run
from tests.test_scoring import NO_FILTER, frame, row

AREA = composed().area
BASE = np.array([30, 0, 5, 1.5, 10, 0.5, 0.5, 0, 0, 0], dtype=np.float64)  # final


def with_border(weights: np.ndarray, border: float) -> np.ndarray:
    return np.where(np.array(WEIGHT_NAMES) == "border", border, weights)


def bricks_table(n_frames: int) -> tuple[pd.DataFrame, list[dict]]:
    """Per frame: the nearest mask is a part of a brick near the image border (IoU 0.3), a whole
    brick lies 5 mm deeper (IoU 0.95); the border weight decides between them: the brick wins
    frame i when the weight exceeds 0.15 / (0.01 + 0.05 i), 15 in frame 0."""
    rows = []
    for i in range(n_frames):
        rows += [row(f"f{i}", 0, 0.90, border=0.03 + 0.05 * i, iou=0.3), row(f"f{i}", 1, 0.905, border=0.02, iou=0.95)]
    frames = [dict(frame(f"f{i}", True), scene=f"s{i // 2}") for i in range(n_frames)]  # two views per scene
    return pd.DataFrame(rows), frames


def tune_config(**changes) -> TuneConfig:
    return dataclasses.replace(composed().tune, **changes)


def test_folds_keep_scenes_together_and_are_seeded() -> None:
    scenes = [f"s{i // 2}" for i in range(20)]
    folds = scene_folds(scenes, 5, 0)
    assert all(folds[i] == folds[i + 1] for i in range(0, 20, 2))
    assert sorted(np.bincount(folds).tolist()) == [4] * 5
    assert np.array_equal(folds, scene_folds(scenes, 5, 0)) and not np.array_equal(folds, scene_folds(scenes, 5, 1))
    with pytest.raises(ValueError, match="3 scene"):
        scene_folds(["a", "b", "c"], 5, 0)


def test_the_objective_mixes_f1_and_the_pickable_rate_over_the_training_frames() -> None:
    c = candidates(*bricks_table(6), NO_FILTER, AREA)
    train = np.array([True, True, True, False, False, False])
    chosen = best_rows(c, BASE)[:3]  # border weight 10: the part in frame 0, the brick in frames 1 and 2
    assert c.metrics["iou"][chosen].tolist() == [0.3, 0.95, 0.95]
    f1 = c.metrics["f1"][chosen].mean()
    pickable = np.mean(c.metrics["iou"][chosen] >= 0.8)
    assert tuning_objective(c, BASE, train, 0.5) == pytest.approx(0.5 * f1 + 0.5 * pickable)
    assert tuning_objective(c, BASE, train, 0.0) == pytest.approx(f1)
    assert np.isnan(tuning_objective(c, BASE, np.zeros(6, dtype=bool), 0.5))
    unknown = [dict(f, instances_visibility_unknown=1) for f in bricks_table(6)[1]]
    c_unknown = candidates(bricks_table(6)[0], unknown, NO_FILTER, AREA)
    assert tuning_objective(c_unknown, BASE, train, 0.5) == pytest.approx(f1)  # no frame defines pickability


def test_tuning_finds_weights_that_beat_the_base_is_seeded_and_reports_every_trial() -> None:
    c = candidates(*bricks_table(12), NO_FILTER, AREA)
    every = np.ones(12, dtype=bool)
    every_brick = tuning_objective(c, with_border(BASE, 30.0), every, 0.5)
    assert tuning_objective(c, with_border(BASE, 0.0), every, 0.5) < every_brick
    fixed = {n: w for n, w in zip(WEIGHT_NAMES, BASE) if n != "border"}
    settings = {"trials_per_fold": 30, "fixed_weight": fixed, "max_weight": {"border": 30.0}}
    tuning = tune_weights(c, every, tune_config(**settings))
    assert tuning.objective == every_brick == tuning_objective(c, tuning.weights, every, 0.5)
    again, reseeded = (tune_weights(c, every, tune_config(**settings, seed=seed)) for seed in (0, 1))
    assert np.array_equal(again.weights, tuning.weights) and again.trial_objectives == tuning.trial_objectives
    assert not np.array_equal(reseeded.weights, tuning.weights)  # the sampler is seeded by tune.seed
    assert len(tuning.trial_objectives) == 30 and max(tuning.trial_objectives) == tuning.objective
    border = WEIGHT_NAMES.index("border")
    assert np.array_equal(np.delete(tuning.weights, border), np.delete(BASE, border)) and tuning.weights[border] > 15
    with pytest.raises(ValueError, match="no evaluated frame"):
        tune_weights(c, np.zeros(12, dtype=bool), tune_config(trials_per_fold=2))


def test_each_frame_is_chosen_with_the_weights_of_its_fold() -> None:
    c = candidates(*bricks_table(6), NO_FILTER, AREA)
    folds = np.array([0, 0, 1, 1, 0, 1])
    fold_weights = np.array([with_border(BASE, 0.0), BASE])
    rows = cross_validated_rows(c, folds, fold_weights)
    for i in range(6):
        assert rows[i] == best_rows(c, fold_weights[folds[i]])[i]
    table = cross_validated_per_frame(c, folds, fold_weights)
    for i in range(6):
        expected = per_frame_table(c, fold_weights[folds[i]]).iloc[i]
        assert table.iloc[i].drop("fold").equals(expected) and table["fold"].iloc[i] == folds[i]
    tune = tune_config(folds=2, trials_per_fold=20)
    tunings, everything = cross_validate(c, folds, tune)
    assert len(tunings) == 2 and all(t.weights[WEIGHT_NAMES.index("depth")] == 30 for t in tunings)
    one_after_another = [tune_weights(c, frames, tune) for frames in (folds != 0, folds != 1, np.ones(6, dtype=bool))]
    for parallel, serial in zip([*tunings, everything], one_after_another):  # the tunings ran in processes
        assert np.array_equal(parallel.weights, serial.weights)
        assert parallel.trial_objectives == serial.trial_objectives
    assert tunings[0].trial_objectives != tunings[1].trial_objectives  # each on its own frames, in order


def test_the_tune_config_is_checked() -> None:
    with pytest.raises(ConfigValueError, match="tune.max_weight"):
        tune_config(max_weight={"colour": 1.0})
    with pytest.raises(ConfigValueError, match="every weight"):
        tune_config(fixed_weight={"depth": 30.0, "border": 10.0})  # border both fixed and tuned
    with pytest.raises(ConfigValueError, match="tune.baseline"):
        composed("tune.baseline=tuned")


def write_bricks_features(folder: Path, n_frames: int) -> tuple[pd.DataFrame, list[dict]]:
    """`bricks_table(n_frames)` as the features stage's file of the default dataset and proposer in `folder`."""
    config = composed()
    table, frames = bricks_table(n_frames)
    metadata = {"frames": frames, "proposer_hash": config_hash(proposer_identity(config.proposals))}
    path = folder / features_path(config.dataset.name, config.proposals.backend)
    path.parent.mkdir(parents=True)
    write_features(path, table, metadata)
    return table, frames


@pytest.mark.stage
def test_the_stage_without_its_flag_says_how_to_run_it(tmp_path: Path) -> None:
    result = run([sys.executable, str(PROJECT / "stages" / "tune.py"), "-m"], tmp_path)  # the sweeper's old form
    assert result.returncode == 2
    assert result.stderr == "tune: error: usage: python stages/tune.py --cross-validate [Hydra overrides]\n"


@pytest.mark.stage
def test_the_stage_says_why_when_the_scenes_are_fewer_than_the_folds(tmp_path: Path) -> None:
    write_bricks_features(tmp_path, 8)  # two views per scene: 4 scenes, 5 folds
    result = run([sys.executable, str(PROJECT / "stages" / "tune.py"), "--cross-validate", "tune.folds=5"], tmp_path)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    paths = {k: tmp_path / p for k, p in tune_paths("synthetic_bricks", "geometric").items()}
    reason = "4 scene(s) cannot be dealt into 5 folds (tune.folds)"
    assert json.loads(paths["metrics"].read_text()) == {"skipped": reason} == json.loads(paths["folds"].read_text())
    assert pd.read_csv(paths["per_frame"]).empty and reason in paths["weights"].read_text()
    (tmp_path / TABLES).mkdir()
    (tmp_path / TABLES / "tuning.md").write_text("|table|\n")
    assert reason in "\n".join(tuning_section(tmp_path, "final", {"skipped": reason}))
