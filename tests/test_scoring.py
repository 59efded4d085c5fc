"""Scoring, the best and topmost masks, their evaluation, and the score configs."""

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf
from omegaconf.errors import MissingMandatoryValue

from binpick.core.compose import compose_conf, to_config
from binpick.core.config import AREA_MODES, AreaConfig, ConfigValueError, FilterConfig, WeightsConfig
from binpick.scoring.features import empty_table
from binpick.scoring.scorer import (
    AREA_COLUMNS,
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
from tests.conftest import PROJECT, THESIS_CONFIGURATIONS, composed

NO_FILTER = composed("filter=none").filter
SAM_FILTER = composed("filter=sam_confidence").filter


def row(
    frame_id: str,
    mask_id: int,
    depth: float,
    area: float = 0.0,
    border: float = 0.0,
    iou: float = 0.5,
    predicted_iou: float = 0.9,
    stability: float = 0.95,
    visible: float = 1.0,
) -> dict:
    return {
        "frame_id": frame_id,
        "mask_id": mask_id,
        "depth_score": depth,
        "var_score": 0.0,
        "area_score_range": area,
        "area_score_upper_limit": 0.0,
        "area_score_gt_relative": area,
        "shape_score": 0.5,
        "border_penalty": border,
        "predicted_iou": predicted_iou,
        "stability_score": stability,
        "sam_iou_score": 1 - predicted_iou,
        "sam_stability_score": 1 - stability,
        "occlusion_score": 0.0,
        "separation_score": 0.0,
        "area_m2": 0.004,
        "iou": iou,
        "precision": iou,
        "recall": 1.0,
        "f1": 2 * iou / (1 + iou),
        "gt_visible_fraction": visible,
        "edge_dist_px": 10.0,
        "gt_instance_id": -1 if np.isnan(iou) else 1,
    }


@pytest.fixture
def table() -> tuple[pd.DataFrame, list[dict]]:
    """f0: the nearest mask is a part (iou 0.3), a whole object is 1 cm deeper; f1: one candidate;
    f2: nothing passes the SAM filter; f3: no ground truth."""
    rows = [
        row("f0", 0, 0.90, area=0.9, iou=0.3),
        row("f0", 1, 0.91, iou=0.95),
        row("f0", 2, 0.99, area=1.0, iou=0.1),
        row("f1", 0, 0.95, iou=0.8, visible=0.5),
        row("f2", 0, 0.92, predicted_iou=0.5),
        row("f3", 0, 0.93, iou=np.nan, visible=np.nan),
        row("f3", 1, 0.90, iou=np.nan, visible=np.nan),
    ]
    frames = [frame(f, f != "f3") for f in ("f0", "f1", "f2", "f3")]
    return pd.DataFrame(rows), frames


def frame(frame_id: str, has_ground_truth: bool, visibility_unknown: int = 0) -> dict:
    """A frame's entry of the features metadata (`binpick.scoring.features.frame_entry`)."""
    return {
        "frame_id": frame_id,
        "has_ground_truth": has_ground_truth,
        "instances_visibility_unknown": visibility_unknown,
    }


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
    many = rng.uniform(0, 10, (50, len(WEIGHT_NAMES)))
    expected = [score_summary(c, w)["best"]["f1"] for w in many]
    np.testing.assert_allclose(many_weights_f1(c, many, chunk=7), expected)


def test_weight_vector_follows_weight_names() -> None:
    final = composed().configurations["final"]
    assert weight_vector(final).tolist() == [float(getattr(final, n)) for n in WEIGHT_NAMES]


def test_gt_relative_area_without_ground_truth_is_refused(table) -> None:
    frame_rows, frames = table
    frame_rows = frame_rows.assign(area_score_gt_relative=np.nan)
    with pytest.raises(ValueError, match="gt_relative needs a dataset with ground truth"):
        candidates(frame_rows, frames, NO_FILTER, AreaConfig("gt_relative"))


def test_every_area_mode_of_the_schema_has_its_column_and_no_other_mode_exists() -> None:
    assert set(AREA_COLUMNS) == set(AREA_MODES)
    with pytest.raises(ConfigValueError, match="area.mode"):
        AreaConfig("bigness")


def test_the_six_thesis_configurations_are_there_with_depth_weight_30_and_no_terms_beyond_the_thesis() -> None:
    configurations = composed().configurations
    assert list(configurations) == [*THESIS_CONFIGURATIONS, "final_occlusion_separation", "final_metric_area"]
    assert [weight_vector(w)[WEIGHT_NAMES.index("depth")] for w in configurations.values()] == [30] * 8
    assert vars(configurations["final"]) == {
        "depth": 30,
        "var": 0,
        "area": 5,
        "shape": 1.5,
        "border": 10,
        "sam_iou": 0.5,
        "sam_stability": 0.5,
        "occlusion": 0,
        "separation": 0,
        "metric_area": 0,
    }
    assert all(
        configurations[c].occlusion == configurations[c].separation == configurations[c].metric_area == 0
        for c in THESIS_CONFIGURATIONS
    )
    beyond = vars(configurations["final_occlusion_separation"])
    assert beyond == vars(configurations["final"]) | {"occlusion": 2, "separation": 2}
    metric = vars(configurations["final_metric_area"])
    assert metric == vars(configurations["final"]) | {"area": 0, "metric_area": 5}


def test_inline_weight_override_of_the_score_config() -> None:
    config = to_config(compose_conf(["weights=final", "weights.border=8"], "score", PROJECT / "conf"))
    assert config.weights.border == 8 and config.configurations["final"].border == 10


def test_missing_weight_is_rejected_naming_it() -> None:
    partial = OmegaConf.load(PROJECT / "conf" / "weights" / "final.yaml")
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


def no_candidate_case(case: str, table) -> tuple[pd.DataFrame, list[dict], FilterConfig]:
    """Datasets of which no frame has a candidate: depth all missing, a filter that keeps
    nothing, a 1x1 frame (its one proposal has no depth), and no frame at all."""
    frame_rows, frames = table
    if case == "no depth":
        return frame_rows.assign(depth_score=np.nan), frames, NO_FILTER
    if case == "filter keeps nothing":
        return frame_rows, frames, FilterConfig(0.99, 0.99)
    if case == "1x1 frame":
        return frame_rows.iloc[:1].assign(frame_id="tiny", depth_score=np.nan), [frame("tiny", True)], NO_FILTER
    return empty_table(), [], NO_FILTER


@pytest.mark.parametrize("case", ["no depth", "filter keeps nothing", "1x1 frame", "no frames"])
def test_no_candidate_in_any_frame_gives_undefined_metrics(case: str, table) -> None:
    frame_rows, frames, filter_cfg = no_candidate_case(case, table)
    c = candidates(frame_rows, frames, filter_cfg, AreaConfig("range"))
    w = weights(depth=30, area=5)
    summary = score_summary(c, w)
    usual = score_summary(candidates(*table, NO_FILTER, AreaConfig("range")), w)
    assert summary.keys() == usual.keys()
    assert summary["best"] == summary["topmost"] == dict.fromkeys(usual["best"])  # every metric None, never 0
    assert summary["frames"] == summary["frames_no_candidate"] == len(frames)
    assert summary["frames_evaluated"] == summary["candidates"] == summary["frames_pickability_unknown"] == 0
    assert summary["candidates_per_frame_mean"] == (0.0 if frames else None)
    per_frame = per_frame_table(c, w)
    usual_columns = per_frame_table(candidates(*table, NO_FILTER, AreaConfig("range")), w).columns
    assert list(per_frame.columns) == list(usual_columns)
    assert per_frame["frame_id"].tolist() == [f["frame_id"] for f in frames]
    assert (per_frame["candidates"] == 0).all() and per_frame["best_mask_id"].isna().all()
    assert per_frame[["best_iou", "topmost_f1", "best_pickable"]].isna().all().all()


def test_ranked_view_without_frame_or_without_candidates_is_empty_with_the_usual_columns(table) -> None:
    c = candidates(*table, SAM_FILTER, AreaConfig("range"))
    w = weights(depth=30, area=5)
    usual = ranked_candidates(c, "f0", w, 3)
    for frame_id in (None, "f2"):  # f2: nothing passes the filter
        ranked = ranked_candidates(c, frame_id, w, 3)
        assert len(ranked) == 0 and list(ranked.columns) == list(usual.columns)
    nothing = candidates(empty_table(), [], NO_FILTER, AreaConfig("range"))
    assert list(ranked_candidates(nothing, None, w, 3).columns) == list(usual.columns)
    with pytest.raises(ValueError, match="'f9' is not in the features table"):
        ranked_candidates(c, "f9", w, 3)


def like_a_capture(table, frame_ids: tuple[str, ...]) -> tuple[pd.DataFrame, list[dict]]:
    """The table with the ground truth of `frame_ids` lacking visible fractions (as captures do), and a
    wall in f1 (matching no object, nearest, too big for the area term)."""
    frame_rows, frames = table
    wall = row("f1", 1, 0.80, area=1.0, iou=0.0, visible=np.nan) | {"gt_instance_id": -1}
    frame_rows = pd.concat([frame_rows, pd.DataFrame([wall])], ignore_index=True)
    unknown = frame_rows["frame_id"].isin(frame_ids)
    frame_rows.loc[unknown, "gt_visible_fraction"] = np.nan
    frames = [frame(f["frame_id"], f["has_ground_truth"], 1 if f["frame_id"] in frame_ids else 0) for f in frames]
    return frame_rows, frames


def test_pickability_is_undefined_where_the_ground_truth_has_no_visible_fractions(table) -> None:
    c = candidates(*like_a_capture(table, ("f1",)), SAM_FILTER, AreaConfig("range"))
    w = weights(depth=30, area=5)
    per_frame = per_frame_table(c, w).set_index("frame_id")
    assert per_frame.loc["f1", "best_mask_id"] == 0 and per_frame.loc["f1", "topmost_mask_id"] == 1  # object, wall
    assert np.isnan(per_frame.loc["f1", "best_pickable"]) and np.isnan(per_frame.loc["f1", "topmost_pickable"])
    assert per_frame.loc["f0", "best_pickable"] == 1.0 and per_frame.loc["f0", "topmost_pickable"] == 0.0
    summary = score_summary(c, w)
    assert summary["frames_evaluated"] == 2 and summary["frames_pickability_unknown"] == 1
    assert summary["best"]["pickable_rate"] == 1.0 and summary["topmost"]["pickable_rate"] == 0.0  # f0 only
    assert summary["best"]["iou"] == pytest.approx((0.95 + 0.8) / 2)  # the other metrics still count f1


def test_without_any_visible_fraction_every_pickable_rate_is_undefined(table) -> None:
    c = candidates(*like_a_capture(table, ("f0", "f1", "f2", "f3")), SAM_FILTER, AreaConfig("range"))
    summary = score_summary(c, weights(depth=30))
    assert summary["best"]["pickable_rate"] is None and summary["topmost"]["pickable_rate"] is None
    assert summary["frames_pickability_unknown"] == summary["frames_evaluated"] == 2


def test_the_ranked_frame_is_the_requested_one_else_the_first() -> None:
    from binpick.scoring.scorer import ranked_frame_id

    assert ranked_frame_id(None, ["a", "b"]) == "a" and ranked_frame_id("b", ["a", "b"]) == "b"
    assert ranked_frame_id(None, []) is None
    with pytest.raises(ValueError, match="output.ranked_frame: frame 'c' is not in the features table"):
        ranked_frame_id("c", ["a", "b"])
