"""The cell-shift benchmark: the generator's depth sensors, colour and light, the metric area
term, and the benchmark's rows computed once."""

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from binpick.core.config import ConfigValueError
from binpick.core.frame import Intrinsics
from binpick.core.memo import Memo
from binpick.picking.picker import Picker
from binpick.report.tables import cell_shift_display, cell_shift_summary, cell_shift_summary_display, cell_shift_table
from binpick.scoring.features import METRIC_AREA_BAND, metric_area_m2, metric_area_score, typical_object_area_m2
from binpick.scoring.scorer import weight_vector
from binpick.shift.cells import FRAME_COLUMNS, cell_shift_results, setting_synth
from binpick.synth.generator import build_scene, hard_surfaces, noisy_depth, projector_shadow, render_scene
from binpick.trial import NO_POSE, OUTCOMES
from tests.conftest import composed

CONFIG = composed("synth.min_bricks=3", "synth.max_bricks=4", "cell_shift.scenes=1")
INTRINSICS = Intrinsics(fx=1000.0, fy=1000.0, cx=32.0, cy=24.0, width=64, height=48)


def test_the_projector_shadow_lies_on_the_far_surface_beside_a_step_as_wide_as_the_disparity_change() -> None:
    depth = np.full((3, 60), 1.0)
    depth[:, 30:] = 0.9  # a nearer surface right of column 30
    shadow = projector_shadow(depth, 1000.0, 0.09)
    width = 1000.0 * 0.09 * (1 / 0.9 - 1 / 1.0)  # 10 pixels of disparity change
    expected = np.zeros(60, dtype=bool)
    expected[[u for u in range(30) if u - 1000.0 * 0.09 / 1.0 > 30 - 1000.0 * 0.09 / 0.9]] = True
    assert (shadow == expected).all() and int(expected.sum()) == round(width) - 1  # columns 21-29
    assert not projector_shadow(depth[:, ::-1], 1000.0, 0.09).any()  # the near surface on the left: lit
    assert not projector_shadow(depth, 1000.0, 0.0).any()  # no baseline, no shadow


def test_hard_surfaces_take_the_darkest_and_most_oblique_pixels_until_the_share_is_lost() -> None:
    depth = np.full((48, 64), 1.0)
    depth[:, 48:] = 1.0 + 0.05 * np.arange(16)  # a steep slope on the right
    rgb = np.full((48, 64, 3), 200, dtype=np.uint8)
    rgb[:24, :48] = 20  # dark top left
    missing = np.zeros((48, 64), dtype=bool)
    missing[40:, :8] = True
    lost = hard_surfaces(depth, rgb, INTRINSICS, missing, 0.65, np.random.default_rng(0))
    assert int((lost | missing).sum()) == round(0.65 * 48 * 64) and not (lost & missing).any()
    dark, bright, slope = lost[:24, :48].mean(), lost[24:40, 8:48].mean(), lost[:, 50:].mean()
    assert dark > 0.95 and slope > 0.95 and bright < 0.1, (dark, bright, slope)
    assert not hard_surfaces(depth, rgb, INTRINSICS, missing, 0.01, np.random.default_rng(0)).any()


@pytest.mark.parametrize("sensor", ["kinect", "realsense"])
def test_each_depth_sensor_loses_what_the_gaussian_one_loses_and_more(sensor: str) -> None:
    base = setting_synth(CONFIG.synth, {}, CONFIG.cell_shift)
    live = build_scene(base, 0)
    try:
        depth_gt, rgb = live_render(live)
        gaussian = noisy_depth(depth_gt, rgb, live.silhouettes.camera.intrinsics, base, np.random.default_rng(5))
        shifted = dataclasses.replace(base, depth_sensor=sensor, dropout_share=0.5)
        other = noisy_depth(depth_gt, rgb, live.silhouettes.camera.intrinsics, shifted, np.random.default_rng(5))
    finally:
        live.close()
    lost, lost_more = np.isnan(gaussian), np.isnan(other)
    assert (lost <= lost_more).all() and lost_more.sum() > lost.sum()
    kept = ~lost_more
    assert np.array_equal(gaussian[kept], other[kept])  # the same noise where both have depth
    if sensor == "realsense":
        assert abs(lost_more.mean() - 0.5) < 0.01


def live_render(live) -> tuple[np.ndarray, np.ndarray]:
    scene, _ = render_scene(live, np.random.default_rng(0))
    return scene.depth_gt_m, scene.rgb


def test_light_and_bin_colour_change_the_image_and_nothing_else() -> None:
    base = setting_synth(CONFIG.synth, {}, CONFIG.cell_shift)
    frames = []
    for synth in (base, dataclasses.replace(base, light_scale=0.5, bin_hue_offset=[0.0, 0.0])):
        live = build_scene(synth, 0)
        try:
            frames.append(render_scene(live, live.rng)[0])
        finally:
            live.close()
    home, dim = frames
    assert np.array_equal(home.segmentation, dim.segmentation) and np.array_equal(home.depth_gt_m, dim.depth_gt_m)
    assert dim.rgb.mean() < 0.75 * home.rgb.mean()


def test_a_setting_names_what_it_may_not_change() -> None:
    with pytest.raises(ValueError, match=r"\['colour'\] are not generator settings"):
        setting_synth(CONFIG.synth, {"colour": "red"}, CONFIG.cell_shift)
    with pytest.raises(ConfigValueError, match="synth.dropout_share"):
        setting_synth(CONFIG.synth, {"depth_sensor": "realsense", "dropout_share": 1.5}, CONFIG.cell_shift)
    with pytest.raises(ConfigValueError, match="synth.depth_sensor"):
        setting_synth(CONFIG.synth, {"depth_sensor": "lidar"}, CONFIG.cell_shift)
    shifted = setting_synth(CONFIG.synth, {"focal_px": 600.0}, CONFIG.cell_shift)
    assert (shifted.focal_px, shifted.seed, shifted.n_scenes) == (600.0, CONFIG.cell_shift.seed, 1)
    assert shifted.seed != CONFIG.synth.seed  # the benchmark never draws the default data's scenes


def test_the_metric_area_is_the_same_object_at_any_distance_focal_length_or_resolution() -> None:
    near = metric_area_m2(np.array([4000.0]), np.array([0.7]), 1000.0, 1000.0)
    far = metric_area_m2(np.array([4000.0 * (0.7 / 1.4) ** 2]), np.array([1.4]), 1000.0, 1000.0)
    long_lens = metric_area_m2(np.array([4000.0 * 1.4**2]), np.array([0.7]), 1400.0, 1400.0)
    assert np.allclose([near, far, long_lens], 4000 * 0.7**2 / 1e6)


def test_the_typical_object_area_is_the_parts_that_stand_out_not_their_faces_or_merges() -> None:
    area = np.array([0.004] * 5 + [0.0041] * 2 + [0.008] * 4 + [0.0005] * 10)
    separation = np.array([0.0] * 7 + [0.5] * 4 + [0.9] * 10)
    assert typical_object_area_m2(area, separation) == pytest.approx(0.004, rel=0.1)
    assert math.isnan(typical_object_area_m2(np.array([np.nan]), np.array([0.0])))


def test_the_metric_area_term_is_zero_in_its_band_and_grows_outside_it() -> None:
    typical = 0.004
    low, high = (typical * f for f in METRIC_AREA_BAND)
    area = np.array([low, typical, high, 2 * high, low / 2, np.nan])
    assert metric_area_score(area, typical).tolist() == pytest.approx([0, 0, 0, 1, 0.5, 0])
    assert metric_area_score(area, math.nan).tolist() == [0.0] * 6  # no typical area: no term


def test_the_benchmark_rows_are_computed_once_and_a_rerun_renders_nothing(tmp_path) -> None:
    cfg = dataclasses.replace(CONFIG.cell_shift, settings={"home": {}, "realsense_50": {"depth_sensor": "realsense"}})
    picker = Picker(dataclasses.replace(CONFIG, weights=CONFIG.configurations["final"]), "final")
    weights = {
        name: weight_vector(CONFIG.configurations[name]) for name in ("depth_only", "final", "final_metric_area")
    }
    memo = Memo(tmp_path)
    rows = cell_shift_results(CONFIG.synth, cfg, picker, weights, CONFIG.trial, memo)
    assert list(rows.columns) == FRAME_COLUMNS and len(rows) == 2 * 3
    assert set(rows["trial_outcome"]) <= {*OUTCOMES, NO_POSE}
    assert rows["success"].isin([0.0, 1.0]).all() and rows["best_f1"].between(0, 1).all()
    assert rows["proposal_best_iou"].between(0, 1).all()
    again = Memo(tmp_path)
    assert cell_shift_results(CONFIG.synth, cfg, picker, weights, CONFIG.trial, again).equals(rows)
    chosen = rows.dropna(subset=["best_mask_id"]).drop_duplicates(["setting", "frame_id", "best_mask_id"])
    assert not again.misses and again.hits["shift_analysis"] == 2
    assert again.hits["shift_pick"] == len(chosen)  # a mask several configurations chose is read once


def test_the_cell_shift_table_has_an_interval_per_setting_and_configuration() -> None:
    frames = pd.DataFrame(
        [
            {
                "setting": s,
                "configuration": c,
                "proposals": 100,
                "proposal_best_iou": 0.9,
                "best_f1": f1,
                "best_pickable": 1.0,
                "success": ok,
            }
            for s in ("home", "kinect")
            for c in ("final", "final_metric_area")
            for f1, ok in ((0.9, 1.0), (0.7, 0.0), (0.8, 1.0))
        ]
    )
    table = cell_shift_table(frames, 200, 0)
    assert list(table[["setting", "configuration"]].itertuples(index=False, name=None)) == [
        ("home", "final"),
        ("home", "final_metric_area"),
        ("kinect", "final"),
        ("kinect", "final_metric_area"),
    ]
    assert table["best_f1"].tolist() == pytest.approx([0.8] * 4) and (table["frames"] == 3).all()
    assert (table["best_f1_low"] <= 0.8).all() and (table["best_f1_high"] >= 0.8).all()
    display = cell_shift_display(table, ("final", "tuned"))
    assert list(display.columns) == [
        "setting",
        "proposals/frame",
        "proposals' best IoU",
        "final F1",
        "final pickable",
        "final success",
    ]


def summary_frames(f1: dict[tuple[str, str], list[float]], pickable: float = 1.0) -> pd.DataFrame:
    """Cell-shift frames of the given best-mask F1 per (setting, configuration), frame after frame."""
    return pd.DataFrame(
        [
            {
                "setting": s,
                "configuration": c,
                "frame_id": f"f{i}",
                "proposals": 100,
                "proposal_best_iou": 0.9,
                "best_f1": v,
                "best_pickable": pickable,
                "success": 1.0,
            }
            for (s, c), values in f1.items()
            for i, v in enumerate(values)
        ]
    )


def test_the_cell_shift_summary_pairs_frames_and_counts_the_settings_that_keep_the_goals() -> None:
    f1 = {
        ("home", "final"): [0.9, 0.9, 0.9],
        ("home", "new"): [0.9, 0.9, 0.9],
        ("kinect", "final"): [0.9, 0.5, 0.7],  # mean 0.7
        ("kinect", "new"): [0.95, 0.55, 0.8],  # mean 0.767; 0.05, 0.05, 0.1 over final, frame by frame
        ("realsense_50", "final"): [0.88, 0.89, 0.87],  # within 0.03 of home
        ("realsense_50", "new"): [0.93, 0.94, 0.92],
    }
    frames = summary_frames(f1)
    shuffled = frames.sample(frac=1.0, random_state=0)  # the pairing is by setting and frame, not by row
    summary = cell_shift_summary(shuffled, cell_shift_table(frames, 200, 0), "final", 500, 0).set_index("configuration")
    assert summary.loc["new", "frames"] == 6 and summary.loc["final", "frames"] == 6  # home left out
    assert summary.loc["new", "best_f1_diff"] == pytest.approx(np.mean([0.05, 0.05, 0.1, 0.05, 0.05, 0.05]))
    assert summary.loc["new", "best_f1_diff_low"] >= 0.05 - 1e-9 and summary.loc["new", "best_f1_diff_high"] <= 0.1
    assert summary.loc["final", "best_f1_diff"] == 0 and summary.loc["final", "best_f1_diff_high"] == 0
    assert summary.loc["new", "best_f1"] == pytest.approx(np.mean(f1[("kinect", "new")] + f1[("realsense_50", "new")]))
    assert summary.loc["final", "f1_within_margin"] == 1 and summary.loc["new", "f1_within_margin"] == 1
    assert (summary["settings"] == 2).all() and (summary["pickable_at_goal"] == 2).all()
    display = cell_shift_summary_display(summary.reset_index(), "final").set_index("configuration")
    assert display.loc["new", "settings with F1 within 0.03 of home"] == "1 of 2"
    assert display.loc["new", "F1 - final, paired"].startswith("0.058 [")


def test_the_cell_shift_summary_without_a_home_setting_counts_no_settings_against_it() -> None:
    frames = summary_frames({("kinect", "final"): [0.9, 0.8], ("kinect", "new"): [0.7, 0.8]}, pickable=0.5)
    summary = cell_shift_summary(frames, cell_shift_table(frames, 200, 0), "final", 200, 0).set_index("configuration")
    assert np.isnan(summary.loc["new", "f1_within_margin"]) and summary.loc["new", "pickable_at_goal"] == 0
    assert summary.loc["new", "best_f1_diff"] == pytest.approx(-0.1)
    display = cell_shift_summary_display(summary.reset_index(), "final").set_index("configuration")
    assert display.loc["new", "settings with F1 within 0.03 of home"] == "-"
