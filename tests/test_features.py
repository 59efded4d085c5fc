"""The features table: every per-mask term against the thesis's formula on hand-made frames, the
inpainting fallback, the evaluation columns, the frame metadata, the Parquet file and the stage."""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import binpick.scoring.features as features
from binpick.core.errors import DatasetError
from binpick.core.frame import Frame, Instance, Intrinsics
from binpick.proposals.cache import cache_path, config_hash, frame_content_hash, write_cached
from binpick.proposals.identity import proposer_identity
from binpick.proposals.records import decode_mask, make_record
from binpick.scoring.features import (
    COLUMNS,
    area_score_gt_relative,
    area_score_range,
    area_score_upper_limit,
    border_penalty,
    compactness,
    contour_perimeter_px,
    edge_distance_px,
    features_table,
    frame_entry,
    frame_features,
    read_features,
    sam_penalty,
    shape_score,
    var_score,
    write_features,
)
from tests.conftest import composed, stage

H, W = 60, 80
PROPOSER_KEY = {"config": {"backend": "geometric"}, "code_sha256": "test"}


def box(y0: int, y1: int, x0: int, x1: int) -> np.ndarray:
    """A (H, W) bool mask of rows y0..y1-1 and columns x0..x1-1."""
    mask = np.zeros((H, W), bool)
    mask[y0:y1, x0:x1] = True
    return mask


def record(mask: np.ndarray, predicted_iou: float = 0.9, stability_score: float = 0.95) -> dict:
    return make_record(mask, predicted_iou, stability_score, [[0.0, 0.0]], [0, 0, W, H], "geometric")


def make_frame(
    depth_m: np.ndarray | None = None, instances: tuple[Instance, ...] | None = None, frame_id: str = "f"
) -> Frame:
    depth = np.full((H, W), 1.0, dtype=np.float32) if depth_m is None else depth_m.astype(np.float32)
    return Frame(
        frame_id, np.zeros((H, W, 3), np.uint8), depth, Intrinsics(W, H, 100.0, 100.0, W / 2, H / 2), instances
    )


def test_depth_score_and_var_score_on_valid_pixels_only() -> None:
    depth = np.full((H, W), 1.0, dtype=np.float32)
    depth[10, 10:15] = [0.90, 0.91, 0.93, np.nan, 0.0]  # NaN and 0 are not valid depth
    depth[20, 10:12] = [0.8, 1.0]
    rows, skipped = frame_features(
        make_frame(depth), [record(box(10, 11, 10, 15)), record(box(20, 21, 10, 12))], math.nan
    )
    assert skipped == 0 and list(rows["mask_id"]) == [0, 1]
    mean = (0.90 + 0.91 + 0.93) / 3
    std = math.sqrt(((0.90 - mean) ** 2 + (0.91 - mean) ** 2 + (0.93 - mean) ** 2) / 3)
    np.testing.assert_allclose(rows["depth_score"], [0.91, 0.9], atol=1e-6)
    np.testing.assert_allclose(rows["depth_std_m"], [std, 0.1], atol=1e-6)
    np.testing.assert_allclose(rows["var_score"], [std / 0.02, 1.0], atol=1e-5)  # 0.1 m / 2 cm capped at 1
    assert not rows["depth_inpainted"].any()
    np.testing.assert_array_equal(var_score(np.array([0.0, 0.01, 0.02, 0.5, np.nan])), [0, 0.5, 1, 1, np.nan])


def test_area_penalties_below_inside_and_above_their_ranges() -> None:
    a = np.array([0.01, 0.02, 0.03, 0.05, 0.1, 0.15, 0.3])
    np.testing.assert_allclose(area_score_range(a), [0.5, 0, 0, 0, 1.0, 2.0, 5.0])
    np.testing.assert_allclose(area_score_upper_limit(a), [0, 0, 0, 0, 0, 0, 1.0])
    np.testing.assert_allclose(area_score_gt_relative(a, 0.02), [0.5, 0, 0.5, 1.5, 4.0, 6.5, 14.0])
    assert np.isnan(area_score_gt_relative(a, math.nan)).all()
    rows, _ = frame_features(make_frame(), [record(box(0, 6, 0, 8)), record(box(0, 30, 0, 80))], 0.01)
    np.testing.assert_allclose(rows["area_norm"], [0.01, 0.5])
    assert list(rows["area_px"]) == [48, 2400]
    np.testing.assert_allclose(rows["area_score_range"], [0.5, 9.0])
    np.testing.assert_allclose(rows["area_score_upper_limit"], [0.0, 0.35 / 0.15])
    np.testing.assert_allclose(rows["area_score_gt_relative"], [0.0, 49.0])


def test_compactness_of_a_disc_a_strip_and_no_contour() -> None:
    yy, xx = np.mgrid[:H, :W]
    disc = (yy - 30) ** 2 + (xx - 40) ** 2 <= 20**2
    strip = box(5, 6, 10, 70)
    rows, _ = frame_features(make_frame(), [record(disc), record(strip), record(box(0, 20, 0, 20))], math.nan)
    c_disc, c_strip, c_corner = rows["compactness"]
    assert 0.9 < c_disc < 1.1
    assert c_strip == pytest.approx(4 * math.pi * 60 / 118**2)  # perimeter of a 1-px line: twice its 59 px
    assert c_strip < 0.06
    # The per-bbox contour equals the one of the whole image, also for a mask touching the border.
    full = [compactness(m.sum(), contour_perimeter_px(m.astype(np.uint8))) for m in (disc, strip, box(0, 20, 0, 20))]
    np.testing.assert_allclose(rows["compactness"], full)
    np.testing.assert_allclose(rows["shape_score"], 1 / (rows["compactness"] + 1))
    empty = np.zeros((H, W), np.uint8)
    assert contour_perimeter_px(empty) == 0.0 and shape_score(compactness(0, contour_perimeter_px(empty))) == 1.0
    np.testing.assert_allclose(shape_score(np.array([0.0, 1.0, 3.0])), [1.0, 0.5, 0.25])


def test_border_distance_from_the_bbox_matches_the_decoded_mask() -> None:
    masks = [box(10, 20, 15, 30), box(0, 5, 30, 40), box(30, 40, 0, 5), box(30, 40, 70, 80), box(50, 60, 30, 40)]
    records = [record(m) for m in masks]
    for r in records:  # SAM's convention: x + w and y + h are the mask's last column and row
        ys, xs = np.nonzero(decode_mask(r))
        x, y, w, h = r["bbox"]
        assert (x, y, x + w, y + h) == (xs.min(), ys.min(), xs.max(), ys.max())
    rows, _ = frame_features(make_frame(), records, math.nan)
    # interior: min(15, 80 - 29, 10, 60 - 19); top, left: 0; right, bottom: W - (W - 1) = 1 as in the thesis
    assert list(rows["edge_dist_px"]) == [10, 0, 0, 1, 1]
    np.testing.assert_allclose(rows["border_penalty"], [1 / 11, 1.0, 1.0, 0.5, 0.5])
    assert list(edge_distance_px(np.array([[15, 10, 14, 9]]), (H, W))) == [10]
    np.testing.assert_allclose(border_penalty(np.array([0, 3])), [1.0, 0.25])


def test_sam_terms_are_one_minus_the_confidences() -> None:
    rows, _ = frame_features(make_frame(), [record(box(10, 20, 10, 20), 0.9, 0.75)], math.nan)
    assert rows["predicted_iou"].item() == pytest.approx(0.9) and rows["stability_score"].item() == pytest.approx(0.75)
    assert rows["sam_iou_score"].item() == pytest.approx(0.1) and rows["sam_stability_score"].item() == pytest.approx(
        0.25
    )
    np.testing.assert_allclose(sam_penalty(np.array([0.0, 1.0])), [1.0, 0.0])


@pytest.fixture
def inpaint_calls(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts the calls of the inpainting inside binpick.scoring.features."""
    calls: list[int] = []
    inpaint = features.inpaint_missing_depth

    def counting(depth_m: np.ndarray) -> np.ndarray:
        calls.append(1)
        return inpaint(depth_m)

    monkeypatch.setattr(features, "inpaint_missing_depth", counting)
    return calls


def test_masks_without_depth_take_the_inpainted_map_once_per_frame(inpaint_calls: list[int]) -> None:
    depth = np.full((H, W), 0.95, dtype=np.float32)
    depth[15:45, 15:65] = np.nan  # a hole in the depth, all around at 0.95 m
    records = [record(box(20, 30, 20, 30)), record(box(5, 10, 5, 10)), record(box(32, 40, 40, 60))]
    rows, _ = frame_features(make_frame(depth), records, math.nan)
    assert list(rows["depth_inpainted"]) == [True, False, True]
    np.testing.assert_allclose(rows["depth_score"], 0.95, atol=0.002)  # millimetre inpainting
    assert len(inpaint_calls) == 1
    frame_features(make_frame(), records, math.nan)  # every mask has depth: no inpainting
    assert len(inpaint_calls) == 1


def test_a_frame_without_any_depth_gives_nan_depth_terms() -> None:
    rows, _ = frame_features(make_frame(np.full((H, W), np.nan)), [record(box(10, 20, 10, 20))], math.nan)
    assert rows["depth_inpainted"].item() and np.isnan(rows["depth_score"].item())
    assert np.isnan(rows["depth_std_m"].item()) and np.isnan(rows["var_score"].item())


def test_evaluation_against_the_instance_of_highest_iou() -> None:
    instances = (Instance(7, box(10, 20, 10, 20), 0.8), Instance(9, box(30, 40, 10, 20), None))
    proposal = box(10, 20, 15, 30) | box(30, 32, 10, 20)  # 50 px on instance 7, 20 px on instance 9, 170 px
    records = [record(proposal), record(box(45, 55, 60, 70)), record(box(30, 40, 10, 20))]
    rows, _ = frame_features(make_frame(instances=instances), records, math.nan)
    assert list(rows["gt_instance_id"]) == [7, -1, 9]
    iou, precision, recall = 50 / (100 + 170 - 50), 50 / 170, 50 / 100
    np.testing.assert_allclose(
        rows.loc[0, ["iou", "precision", "recall", "f1"]].to_numpy(float),
        [iou, precision, recall, 2 * precision * recall / (precision + recall)],
    )
    np.testing.assert_allclose(rows.loc[1, ["iou", "precision", "recall", "f1"]].to_numpy(float), 0.0)  # no overlap
    np.testing.assert_allclose(rows.loc[2, ["iou", "precision", "recall", "f1"]].to_numpy(float), 1.0)
    np.testing.assert_array_equal(rows["gt_visible_fraction"], [0.8, np.nan, np.nan])
    assert rows["has_ground_truth"].all()
    without, _ = frame_features(make_frame(), records, math.nan)
    assert list(without["gt_instance_id"]) == [-1, -1, -1] and not without["has_ground_truth"].any()
    assert without[["iou", "precision", "recall", "f1", "gt_visible_fraction"]].isna().all().all()


def test_zero_area_masks_are_skipped_and_counted_and_one_candidate_works() -> None:
    empty = np.zeros((H, W), bool)
    rows, skipped = frame_features(make_frame(), [record(empty), record(box(10, 20, 10, 20)), record(empty)], 0.02)
    assert skipped == 2 and list(rows["mask_id"]) == [1] and rows["frame_id"].tolist() == ["f"]
    assert list(rows.columns) == list(COLUMNS) and rows.dtypes.astype(str).to_dict() == COLUMNS
    nothing, skipped = frame_features(make_frame(), [record(empty)], 0.02)
    assert skipped == 1 and len(nothing) == 0 and list(nothing.columns) == list(COLUMNS)


def test_a_bbox_that_cuts_its_mask_is_rejected() -> None:
    broken = record(box(10, 20, 10, 20))
    broken["bbox"] = [10.0, 10.0, 4.0, 4.0]
    with pytest.raises(ValueError, match="does not hold its record.s mask of 100 px"):
        frame_features(make_frame(), [broken], math.nan)


def cache(tmp_path: Path, frame: Frame, records: list[dict]) -> None:
    write_cached(
        cache_path(tmp_path, frame.frame_id),
        frame.frame_id,
        frame_content_hash(frame),
        config_hash(PROPOSER_KEY),
        PROPOSER_KEY,
        records,
    )


def test_table_over_frames_with_metadata_for_frames_without_rows(tmp_path: Path) -> None:
    gt = make_frame(instances=(Instance(1, box(0, 6, 0, 8), 1.0), Instance(2, box(10, 40, 0, 80), 0.9)), frame_id="a")
    bare = make_frame(np.full((H, W), 0.9), frame_id="b")
    none = make_frame(np.full((H, W), 0.8), instances=(), frame_id="c")
    frames = {f.frame_id: f for f in (gt, bare, none)}
    cache(tmp_path, gt, [record(box(0, 6, 0, 8)), record(np.zeros((H, W), bool)), record(box(10, 20, 10, 20))])
    cache(tmp_path, bare, [])
    cache(tmp_path, none, [record(box(5, 10, 5, 10))])
    table, metadata = features_table(["a", "b", "c"], frames.__getitem__, PROPOSER_KEY, tmp_path)
    assert list(zip(table["frame_id"], table["mask_id"])) == [("a", 0), ("a", 2), ("c", 0)]
    assert metadata["gt_mean_area_fraction"] == pytest.approx((0.01 + 0.5) / 2)
    np.testing.assert_allclose(table["area_score_gt_relative"].iloc[0], abs(0.01 - 0.255) / 0.255)
    assert metadata["frames"] == [
        {
            "frame_id": "a",
            "scene": "a",
            "has_ground_truth": True,
            "proposals": 3,
            "zero_area_skipped": 1,
            "instances": 2,
            "instances_visible_95": 1,
            "instances_visibility_unknown": 0,
        },
        {
            "frame_id": "b",
            "scene": "b",
            "has_ground_truth": False,
            "proposals": 0,
            "zero_area_skipped": 0,
            "instances": 0,
            "instances_visible_95": 0,
            "instances_visibility_unknown": 0,
        },
        {
            "frame_id": "c",
            "scene": "c",
            "has_ground_truth": True,
            "proposals": 1,
            "zero_area_skipped": 0,
            "instances": 0,
            "instances_visible_95": 0,
            "instances_visibility_unknown": 0,
        },
    ]
    assert metadata["proposer_hash"] == config_hash(PROPOSER_KEY) and metadata["proposer"] == PROPOSER_KEY["config"]
    assert table.loc[2, "gt_instance_id"] == -1 and table.loc[2, "iou"] == 0.0  # ground truth without instance
    with pytest.raises(DatasetError, match="run the masks stage") as error:
        features_table(["a"], frames.__getitem__, dict(PROPOSER_KEY, code_sha256="other"), tmp_path)
    assert error.value.path == cache_path(tmp_path, "a")
    cache_path(tmp_path, "b").write_text("{trunc")
    with pytest.raises(DatasetError, match="corrupt proposal cache"):
        features_table(["b"], frames.__getitem__, PROPOSER_KEY, tmp_path)


def test_instances_of_unknown_visibility_are_counted_not_taken_as_whole() -> None:
    captured = make_frame(instances=(Instance(1, box(0, 6, 0, 8), None), Instance(2, box(10, 20, 0, 8), None)))
    entry = frame_entry(captured, proposals=4, zero_area_skipped=0)
    assert entry["instances"] == 2 and entry["instances_visibility_unknown"] == 2
    assert entry["instances_visible_95"] is None  # undefined, not 2
    mixed = make_frame(instances=(Instance(1, box(0, 6, 0, 8), 1.0), Instance(2, box(10, 20, 0, 8), None)))
    assert frame_entry(mixed, 4, 0)["instances_visible_95"] is None
    assert frame_entry(mixed, 4, 0)["instances_visibility_unknown"] == 1
    known = make_frame(instances=(Instance(1, box(0, 6, 0, 8), 1.0), Instance(2, box(10, 20, 0, 8), 0.94)))
    assert frame_entry(known, 4, 0)["instances_visible_95"] == 1


def test_without_ground_truth_the_relative_area_is_nan(tmp_path: Path) -> None:
    frame = make_frame()
    cache(tmp_path, frame, [record(box(5, 10, 5, 10))])
    table, metadata = features_table(["f"], {"f": frame}.__getitem__, PROPOSER_KEY, tmp_path)
    assert metadata["gt_mean_area_fraction"] is None and table["area_score_gt_relative"].isna().all()


def test_write_read_round_trip_and_broken_files(tmp_path: Path) -> None:
    rows, _ = frame_features(
        make_frame(instances=(Instance(1, box(0, 6, 0, 8), None),)),
        [record(box(0, 6, 0, 8)), record(box(10, 20, 10, 20))],
        0.01,
    )
    metadata = {"frames": [{"frame_id": "f", "proposals": 2}], "gt_mean_area_fraction": 0.01}
    path = tmp_path / "out" / "geometric.parquet"
    write_features(path, rows, metadata)
    table, read_metadata = read_features(path)
    pd.testing.assert_frame_equal(table, rows)
    assert read_metadata == metadata and not list(path.parent.glob(".*tmp*"))
    with pytest.raises(DatasetError, match="no features file") as error:
        read_features(tmp_path / "missing.parquet")
    assert error.value.path == tmp_path / "missing.parquet"
    corrupt = tmp_path / "corrupt.parquet"
    corrupt.write_bytes(path.read_bytes()[:100])
    with pytest.raises(DatasetError, match="not a Parquet file") as error:
        read_features(corrupt)
    assert error.value.path == corrupt
    plain = tmp_path / "plain.parquet"
    rows.to_parquet(plain)
    with pytest.raises(DatasetError, match="lacks the 'binpick' metadata"):
        read_features(plain)


@pytest.mark.stage
def test_features_stage_on_any_dataset(tiny_sileane: Path, tmp_path: Path) -> None:
    overrides = ["dataset=sileane", f"dataset.root={tiny_sileane}"]
    for name in ("masks", "features"):
        result = stage(name, *overrides, cwd=tmp_path)
        assert result.returncode == 0, result.stderr
    table, metadata = read_features(tmp_path / "data/features/sileane/geometric.parquet")
    cached = [
        json.loads((tmp_path / f"data/proposals/sileane/geometric/{f}.json").read_text())
        for f in ("brick_0_000", "brick_0_001")
    ]
    assert [f["frame_id"] for f in metadata["frames"]] == ["brick_0_000", "brick_0_001"]
    assert [f["proposals"] for f in metadata["frames"]] == [len(c["records"]) for c in cached]
    assert len(table) == sum(f["proposals"] - f["zero_area_skipped"] for f in metadata["frames"]) > 0
    expected = config_hash(proposer_identity(composed(*overrides).proposals))  # the configuration's, not a file's
    assert metadata["proposer_hash"] == expected and [c["proposer_hash"] for c in cached] == [expected] * 2
    assert metadata["proposer"] == vars(composed(*overrides).proposals)
    assert metadata["dataset"] == {"name": "sileane", "root": str(tiny_sileane)}
    assert metadata["gt_mean_area_fraction"] == pytest.approx((72 + 104) / 2 / (32 * 24))
    assert table["has_ground_truth"].all() and table["iou"].between(0, 1).all()
    assert {1, 2} <= set(table["gt_instance_id"]) <= {-1, 1, 2}  # both objects matched by some proposal
    assert "features: 2 frames" in result.stdout + result.stderr
