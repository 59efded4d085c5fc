"""Scoring, the best and topmost masks, their evaluation, and the score configs."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import MissingMandatoryValue

from binpick.core.config import AreaConfig, FilterConfig, WeightsConfig
from binpick.scoring.scorer import (
    WEIGHT_NAMES,
    best_rows,
    candidates,
    many_weights_f1,
    per_frame_table,
    ranked_candidates,
    score_summary,
    segment_argmin,
    topmost_rows,
    weight_vector,
)

CONF = Path(__file__).resolve().parents[1] / "conf"
WEIGHT_OPTIONS = sorted(p.stem for p in (CONF / "weights").glob("*.yaml"))
NO_FILTER = FilterConfig(None, None)
SAM_FILTER = FilterConfig(0.8, 0.9)


def row(frame_id: str, mask_id: int, depth: float, area: float = 0.0, border: float = 0.0, iou: float = 0.5,
        predicted_iou: float = 0.9, stability: float = 0.95, visible: float = 1.0) -> dict:
    return {
        "frame_id": frame_id, "mask_id": mask_id, "depth_score": depth, "var_score": 0.0,
        "area_score_range": area, "area_score_upper_limit": 0.0, "area_score_gt_relative": area,
        "shape_score": 0.5, "border_penalty": border, "predicted_iou": predicted_iou, "stability_score": stability,
        "sam_iou_score": 1 - predicted_iou, "sam_stability_score": 1 - stability, "iou": iou, "precision": iou,
        "recall": 1.0, "f1": 2 * iou / (1 + iou), "gt_visible_fraction": visible, "edge_dist_px": 10.0,
        "gt_instance_id": -1 if np.isnan(iou) else 1,
    }


@pytest.fixture
def table() -> tuple[pd.DataFrame, list[dict]]:
    """f0: the nearest mask is a part (iou 0.3), a whole object is 1 cm deeper; f1: one candidate;
    f2: nothing passes the SAM filter; f3: no ground truth."""
    rows = [
        row("f0", 0, 0.90, area=0.9, iou=0.3), row("f0", 1, 0.91, iou=0.95), row("f0", 2, 0.99, area=1.0, iou=0.1),
        row("f1", 0, 0.95, iou=0.8, visible=0.5),
        row("f2", 0, 0.92, predicted_iou=0.5),
        row("f3", 0, 0.93, iou=np.nan, visible=np.nan), row("f3", 1, 0.90, iou=np.nan, visible=np.nan),
    ]
    frames = [{"frame_id": f, "has_ground_truth": f != "f3"} for f in ("f0", "f1", "f2", "f3")]
    return pd.DataFrame(rows), frames


def weights(**values: float) -> np.ndarray:
    return np.array([values.get(n, 0.0) for n in WEIGHT_NAMES])


def test_segment_argmin_takes_the_first_minimum() -> None:
    values = np.array([[3.0], [1.0], [1.0], [5.0], [2.0], [2.0]])
    assert segment_argmin(values, np.array([0, 3])).ravel().tolist() == [1, 4]


def test_depth_only_picks_the_topmost_mask(table) -> None:
    c = candidates(*table, SAM_FILTER, AreaConfig("range"))
    assert best_rows(c, weights(depth=30)).tolist() == topmost_rows(c).tolist()
    assert c.mask_id[topmost_rows(c)].tolist() == [0, 0, 1]  # f0, f1, f3 (f2 has no candidate)


def test_area_term_moves_the_pick_to_the_whole_object(table) -> None:
    c = candidates(*table, SAM_FILTER, AreaConfig("range"))
    summary = score_summary(c, weights(depth=30, area=5))
    assert summary["best"]["iou"] == pytest.approx((0.95 + 0.8) / 2)
    assert summary["topmost"]["iou"] == pytest.approx((0.3 + 0.8) / 2)
    assert summary["frames_evaluated"] == 2 and summary["frames_no_candidate"] == 1
    assert summary["frames_without_ground_truth"] == 1 and summary["candidates"] == 6
    assert summary["best"]["pickable_rate"] == pytest.approx(0.5)  # f1's object is half hidden


def test_no_filter_keeps_low_confidence_masks(table) -> None:
    c = candidates(*table, NO_FILTER, AreaConfig("range"))
    assert c.frames_no_candidate == [] and len(c.mask_id) == 7


def test_per_frame_table_and_ranked_view(table) -> None:
    c = candidates(*table, SAM_FILTER, AreaConfig("range"))
    w = weights(depth=30, area=5, border=2)
    frames = per_frame_table(c, w)
    assert frames["frame_id"].tolist() == ["f0", "f1", "f2", "f3"]
    f0 = frames.iloc[0]
    assert f0["best_mask_id"] == 1 and f0["topmost_mask_id"] == 0
    weighted = sum(f0[f"best_{n}_weighted"] for n in WEIGHT_NAMES)
    assert weighted == pytest.approx(f0["best_score"])
    assert np.isnan(frames.iloc[2]["best_iou"]) and frames.iloc[2]["candidates"] == 0
    assert np.isnan(frames.iloc[3]["best_iou"]) and frames.iloc[3]["best_mask_id"] == 1  # scored, not evaluated
    ranked = ranked_candidates(c, "f0", w, k=2)
    assert ranked["mask_id"].tolist() == [1, 0] and ranked["score"].is_monotonic_increasing
    assert ranked[[f"{n}_weighted" for n in WEIGHT_NAMES]].sum(axis=1).to_numpy() == pytest.approx(ranked["score"])


def test_many_weights_agree_with_one_at_a_time(table) -> None:
    c = candidates(*table, NO_FILTER, AreaConfig("range"))
    rng = np.random.default_rng(0)
    many = rng.uniform(0, 10, (50, 7))
    expected = [score_summary(c, w)["best"]["f1"] for w in many]
    np.testing.assert_allclose(many_weights_f1(c, many, chunk=7), expected)


@pytest.mark.parametrize("bad", [float("nan"), -1.0, float("inf")])
def test_nan_or_negative_weights_are_refused(bad: float) -> None:
    values = {n: 1.0 for n in WEIGHT_NAMES}
    values["border"] = bad
    with pytest.raises(ValueError, match="weights.border"):
        weight_vector(WeightsConfig(**values))


def test_gt_relative_area_without_ground_truth_is_refused(table) -> None:
    frame_rows, frames = table
    frame_rows = frame_rows.assign(area_score_gt_relative=np.nan)
    with pytest.raises(ValueError, match="gt_relative needs a dataset with ground truth"):
        candidates(frame_rows, frames, NO_FILTER, AreaConfig("gt_relative"))
    with pytest.raises(ValueError, match="area.mode must be one of"):
        candidates(frame_rows, frames, NO_FILTER, AreaConfig("bigness"))


def compose_score(overrides: list[str]):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="score", overrides=overrides)


@pytest.mark.parametrize("option", WEIGHT_OPTIONS)
def test_every_weight_configuration_composes(option: str) -> None:
    cfg = compose_score([f"weights={option}"])
    vector = weight_vector(OmegaConf.to_object(cfg.weights))
    assert vector[WEIGHT_NAMES.index("depth")] == 30


def test_the_six_thesis_configurations_are_there() -> None:
    assert WEIGHT_OPTIONS == sorted(["depth_only", "depth_var", "depth_var_area", "depth_var_area_shape",
                                     "depth_var_area_shape_border", "final"])
    final = OmegaConf.load(CONF / "weights" / "final.yaml")
    assert dict(final) == {"depth": 30, "var": 0, "area": 5, "shape": 1.5, "border": 10, "sam_iou": 0.5,
                           "sam_stability": 0.5}


@pytest.mark.parametrize("option", ["range", "upper_limit", "gt_relative"])
def test_every_area_mode_and_filter_composes(option: str) -> None:
    for filter_option in ("none", "sam_confidence"):
        cfg = compose_score([f"area={option}", f"filter={filter_option}"])
        assert OmegaConf.to_object(cfg.area).mode == option


def test_inline_weight_override() -> None:
    assert compose_score(["weights=final", "weights.border=8"]).weights.border == 8


def test_unknown_weight_key_is_rejected_naming_it() -> None:
    with pytest.raises(ConfigCompositionException) as info:
        compose_score(["weights.bordr=8"])
    assert "bordr" in str(info.value.__cause__ or info.value)


def test_missing_weight_is_rejected_naming_it(tmp_path: Path) -> None:
    partial = OmegaConf.load(CONF / "weights" / "final.yaml")
    del partial["border"]
    with pytest.raises(MissingMandatoryValue, match="border"):
        OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(WeightsConfig), partial))


def test_a_mask_matching_no_object_is_not_pickable(table) -> None:
    frame_rows, frames = table
    wall = row("f1", 1, 0.80, iou=0.0, visible=np.nan) | {"gt_instance_id": -1}
    frame_rows = pd.concat([frame_rows, pd.DataFrame([wall])], ignore_index=True)
    c = candidates(frame_rows, frames, SAM_FILTER, AreaConfig("range"))
    top = topmost_rows(c)
    assert c.mask_id[top[1]] == 1  # the wall is nearest in f1
    summary = score_summary(c, weights(depth=30))
    assert summary["topmost"]["pickable_rate"] == pytest.approx(0.0)  # f0 picks a part, f1 the wall
