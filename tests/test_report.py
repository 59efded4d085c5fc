"""The report: bootstrap intervals, Table 11 with gaps, and the report stage end to end."""

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from binpick.core.frame import Frame, Instance, Intrinsics
from binpick.core.paths import TABLES, results_dir, score_metrics_path
from binpick.report.figures import (
    METRIC_BAR_GID,
    border_distance_figure,
    border_distance_summary,
    metrics_figure,
    ranked_candidates_figure,
)
from binpick.report.tables import (
    CONFIDENCE,
    ConfigurationResult,
    best_and_topmost_table,
    bin_clearing_table,
    bootstrap_mean,
    display_table,
    read_configuration,
    report_page,
    table1,
    write_table,
)
from binpick.scoring.features import empty_table, read_features, write_features
from binpick.scoring.scorer import (
    SUMMARY_METRICS,
    candidates,
    per_frame_table,
    ranked_candidates,
    score_summary,
    weight_vector,
)
from tests.conftest import composed, stage

EPISODES = composed().episodes


def test_bootstrap_interval_contains_the_mean_and_shrinks_with_more_frames() -> None:
    rng = np.random.default_rng(1)
    few, many = rng.uniform(0, 1, 10), rng.uniform(0, 1, 1000)
    mean, low, high = bootstrap_mean(few, 2000, 0)
    assert low < mean < high and mean == pytest.approx(few.mean())
    _, low_many, high_many = bootstrap_mean(many, 2000, 0)
    assert high_many - low_many < (high - low) / 3
    assert all(np.isnan(bootstrap_mean(np.array([np.nan]), 100, 0)))


def per_frame(best_f1: list[float], has_gt: list[bool]) -> pd.DataFrame:
    rows = []
    for i, (f1, gt) in enumerate(zip(best_f1, has_gt)):
        row = {"frame_id": f"f{i}", "has_ground_truth": gt, "best_edge_dist_px": 10.0 * i}
        for who in ("best", "topmost"):
            for m in ("iou", "precision", "recall", "f1", "pickable"):
                row[f"{who}_{m}"] = (f1 if who == "best" else f1 / 2) if gt else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def metrics(evaluated: int, pickability_unknown: int = 0) -> dict:
    return {"frames_evaluated": evaluated, "frames_pickability_unknown": pickability_unknown, "frames_no_candidate": 0}


def test_table11_marks_a_missing_configuration_and_keeps_the_rest() -> None:
    results = [
        ConfigurationResult("depth_only", None, None),
        ConfigurationResult("final", metrics(3), per_frame([0.9, 0.8, 1.0], [True] * 3)),
    ]
    table = best_and_topmost_table(results, 500, 0)
    assert table["configuration"].tolist() == ["depth_only", "final", "topmost mask"]
    assert table["missing"].tolist() == [True, False, False]
    assert table.loc[1, "f1"] == pytest.approx(0.9) and table.loc[2, "f1"] == pytest.approx(0.45)
    shown = display_table(table, "configuration", SUMMARY_METRICS, ["frames_evaluated"])
    assert shown.loc[0, "f1"] == "missing" and shown.loc[1, "f1"].startswith("0.900 [")


def test_zero_evaluated_frames_give_undefined_intervals_not_zero() -> None:
    results = [ConfigurationResult("final", metrics(0), per_frame([0.0, 0.0], [False, False]))]
    table = best_and_topmost_table(results, 500, 0)
    assert np.isnan(table.loc[0, "f1"]) and np.isnan(table.loc[0, "f1_low"])
    shown = display_table(table, "configuration", SUMMARY_METRICS, ["frames_evaluated"])
    assert shown.loc[0, "f1"] == "undefined" and shown.loc[0, "frames_evaluated"] == 0


def test_empty_per_frame_table_renders_undefined() -> None:
    empty = per_frame([], []).reindex(columns=per_frame([1.0], [True]).columns)
    table = best_and_topmost_table([ConfigurationResult("final", metrics(0), empty)], 100, 0)
    assert np.isnan(table.loc[0, "iou"])
    assert (
        table1(pd.DataFrame(columns=["frame_id", "visible_fraction", "iou", "precision", "recall", "f1"]), 0.5, 100, 0)[
            "iou"
        ]
        .isna()
        .all()
    )


def test_table11_counts_the_frames_of_unknown_pickability_next_to_the_evaluated_ones() -> None:
    frames = per_frame([0.9, 0.8, 1.0], [True] * 3).assign(best_pickable=np.nan, topmost_pickable=np.nan)
    table = best_and_topmost_table([ConfigurationResult("final", metrics(3, pickability_unknown=3), frames)], 200, 0)
    assert table["frames_pickability_unknown"].tolist() == [3, 3]
    assert table["pickable_rate"].isna().all() and table.loc[0, "f1"] == pytest.approx(0.9)
    counts = ["frames_evaluated", "frames_pickability_unknown", "frames_no_candidate"]
    assert list(table.columns[-4:]) == [*counts, "missing"]
    shown = display_table(table, "configuration", SUMMARY_METRICS, counts)
    assert shown["pickable_rate"].tolist() == ["undefined"] * 2
    assert shown["frames_pickability_unknown"].tolist() == [3, 3]


def test_the_report_of_a_dataset_without_any_candidate_says_undefined(tmp_path: Path) -> None:
    config = composed("filter=none")
    frames = [{"frame_id": f"f{i}", "has_ground_truth": True, "instances_visibility_unknown": 0} for i in range(3)]
    c = candidates(empty_table(), frames, config.filter, config.area)
    w = weight_vector(config.configurations["final"])
    folder = tmp_path / "results" / "final"
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text(json.dumps(score_summary(c, w)))
    per_frame_table(c, w).to_csv(folder / "per_frame.csv", index=False)
    result = read_configuration(folder / "per_frame.csv", folder / "metrics.json", "final")
    assert result.metrics is not None and len(result.per_frame) == 3  # present, not "missing"
    table = best_and_topmost_table([result], 100, 0)
    metric_names = ["iou", "precision", "recall", "f1", "pickable_rate"]
    assert table[metric_names].isna().all().all() and not table["missing"].any()
    assert table["frames_evaluated"].tolist() == [0, 0] and table["frames_no_candidate"].tolist() == [3, 3]
    counts = ["frames_evaluated", "frames_pickability_unknown", "frames_no_candidate"]
    shown = display_table(table, "configuration", tuple(metric_names), counts)
    assert (shown[metric_names] == "undefined").all().all()
    out = tmp_path / "report"
    tables = out / TABLES
    tables.mkdir(parents=True)
    write_table(shown, tables / "table11", "Table 11")
    write_table(bin_clearing_table({"final": None}), tables / "bin_clearing", "Bin clearing")
    write_table(
        display_table(
            table1(
                pd.DataFrame(columns=["frame_id", "visible_fraction", "iou", "precision", "recall", "f1"]), 0.5, 100, 0
            ),
            "instances",
            ("iou", "precision", "recall", "f1"),
            ["count"],
        ),
        tables / "table1",
        "Table 1",
    )
    border = border_distance_summary({"final": result.per_frame["best_edge_dist_px"].to_numpy()})
    page = report_page("tiny", "geometric", out, [], border, "final", "final", [], EPISODES)
    assert page.count("| undefined") >= len(metric_names) + 4 and "0.000 [" not in page
    assert border["frames"].tolist() == [0] and np.isnan(border.loc[0, "median_px"])
    bars = [p for p in metrics_figure(table, CONFIDENCE).axes[0].patches if p.get_gid() == METRIC_BAR_GID]
    assert bars == []  # undefined metrics draw no (zero) bar
    ranked = ranked_candidates_figure(ranked_candidates(c, "f0", w, 10), "final", "f0")
    assert "no candidate in this frame" in [t.get_text() for t in ranked.axes[0].texts]
    distance = border_distance_figure({"final": result.per_frame["best_edge_dist_px"].to_numpy()})
    assert "no frames" in [t.get_text() for t in distance.axes[0].texts]
    plt.close("all")


def test_the_page_states_the_thresholds_the_code_uses(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import binpick.report.tables as tables

    monkeypatch.setattr(tables, "PICKABLE_VISIBLE_FRACTION", 0.9)
    monkeypatch.setattr(tables, "PICKABLE_MIN_IOU", 0.6)
    monkeypatch.setattr(tables, "BORDER_TOUCH_PX", 7.0)
    monkeypatch.setattr(tables, "CONFIDENCE", 0.9)
    (tmp_path / TABLES).mkdir()
    for name in ("table11", "table1", "bin_clearing"):
        (tmp_path / TABLES / f"{name}.md").write_text("|table|\n")
    page = report_page("tiny", "geometric", tmp_path, [], pd.DataFrame(), "final", "final", [], EPISODES)
    assert "at least 90 % visible (IoU >= 0.6 with it)" in page and "within 7 px of the image border" in page
    assert "90 % bootstrap intervals" in page and "95" not in page


def test_the_bin_clearing_table_names_the_main_failure_and_marks_what_did_not_run() -> None:
    summary = {
        "episodes": 5,
        "objects": 31,
        "cleared": 27,
        "cleared_share": 27 / 31,
        "attempts": 43,
        "attempts_per_object": 43 / 27,
        "outcomes": {"success": 25, "no_contact": 16, "dragged_others": 2},
        "ends": {"cleared": 3, "attempt_limit": 2},
    }
    table = bin_clearing_table({"final": summary, "depth_only": None, "tuned": {"not_run": "no ground truth"}})
    assert table["configuration"].tolist() == ["final", "depth_only", "tuned"]
    assert table.loc[0, "main_failure"] == "no_contact" and table.loc[1, "main_failure"] == "missing"
    assert table.loc[2, "main_failure"] == "not run: no ground truth"
    assert table.loc[0, "no_contact"] == 16 and table.loc[0, "ended_attempt_limit"] == 2
    assert np.isnan(table.loc[1, "cleared_share"]) and np.isnan(table.loc[2, "cleared_share"])


def test_dataset_summary_counts_visible_instances_with_the_pickability_threshold(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import binpick.report.preview as preview

    instances = tuple(Instance(i, np.ones((2, 2), bool), v) for i, v in enumerate((0.5, 0.92, 0.97, None), start=1))
    frame = Frame(
        "f", np.zeros((2, 2, 3), np.uint8), np.ones((2, 2), np.float32), Intrinsics(2, 2, 1.0, 1.0, 1.0, 1.0), instances
    )
    assert preview.dataset_summary([frame])["instances_visible_at_least_95_percent"] == 1
    monkeypatch.setattr(preview, "PICKABLE_VISIBLE_FRACTION", 0.9)
    assert preview.dataset_summary([frame])["instances_visible_at_least_95_percent"] == 2


@pytest.mark.stage
def test_report_stage_end_to_end_with_a_missing_configuration_and_one_without_candidates(tmp_path: Path) -> None:
    data = ["dataset=synthetic_bricks", f"synth.out_dir={tmp_path / 'bricks'}"]
    for name, extra in (("synth", ["synth.n_scenes=2"]), ("masks", []), ("proposal_quality", []), ("features", [])):
        result = stage(name, *data, *extra, cwd=tmp_path)
        assert result.returncode == 0, result.stderr[-2000:]
    result = stage("tune", "--cross-validate", *data, "tune.folds=2", "tune.trials_per_fold=4", cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    features = tmp_path / "data" / "features" / "synthetic_bricks" / "geometric.parquet"
    runs = [(w, [f"weights={w}"], False) for w in ("depth_only", "final", "depth_var")]
    runs.append(("final", ["weights=final", "filter=none"], True))  # as the score stage runs it without the pre-filter
    for weights, overrides, without_prefilter in runs:
        if weights == "depth_var":  # as if no frame had any depth: no mask is a candidate
            table, metadata = read_features(features)
            write_features(features, table.assign(depth_score=np.nan), metadata)
        folder = results_dir("synthetic_bricks", "geometric", weights, without_prefilter)
        result = stage("score", *data, *overrides, f"hydra.run.dir={folder}", cwd=tmp_path)
        assert result.returncode == 0, result.stderr[-2000:]
        metrics = tmp_path / score_metrics_path("synthetic_bricks", "geometric", weights, without_prefilter)
        metrics.parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / folder / "metrics.json").rename(metrics)  # where the pipeline's score stage writes it
    result = stage("report", *data, "report.overlay_frames=2", "report.bootstrap_resamples=200", cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    page = (tmp_path / "reports" / "synthetic_bricks" / "README.md").read_text()
    out = tmp_path / "reports" / "synthetic_bricks" / "tables"
    unscored = [
        "depth_var_area",
        "depth_var_area_shape",
        "depth_var_area_shape_border",
        "final_occlusion_separation",
        "final_metric_area",
    ]
    assert f"**Missing results** for configuration(s) {', '.join(f'`{m}`' for m in unscored)}" in page
    for figure in ("metrics.png", "overlays.png", "ranked_candidates.png", "border_distance.png"):
        assert f"](figures/{figure})" in page and (out.parent / "figures" / figure).stat().st_size > 10_000
    table = pd.read_csv(out / "table11.csv").set_index("configuration")
    oracle = "oracle: most visible, topmost object"  # no trial stage ran: marked missing
    assert table.index.tolist() == [
        "depth_only",
        "depth_var",
        *unscored[:3],
        "final",
        *unscored[3:],
        "tuned",
        "topmost mask",
        oracle,
    ]
    assert table["missing"].tolist() == [False, False, True, True, True, False, True, True, False, False, True]
    assert "**Missing**: the cell shift's rows" in page  # no score stage ran either
    tuning = pd.read_csv(out / "tuning.csv").set_index("configuration")  # 2 folds: each frame chosen by the other's
    assert tuning.loc["final", "f1_diff"] == 0 and tuning.loc["tuned", ["f1", "f1_diff"]].notna().all()
    assert tuning.loc[unscored, "missing"].all() and "## Beyond the thesis" in page
    assert table.loc[["depth_only", "final"], "frames_evaluated"].tolist() == [2, 2]
    nothing = table.loc["depth_var"]  # no candidate in any frame: undefined, not zero
    assert nothing[["iou", "f1", "pickable_rate"]].isna().all() and nothing["frames_no_candidate"] == 2
    assert nothing["frames_evaluated"] == 0
    shown = (out / "table11.md").read_text().splitlines()
    assert [line for line in shown if line.startswith("| depth_var ")][0].count("undefined") == 11  # poses, trials: 6
    assert "\\begin{tabular}" in (out / "table11.tex").read_text()
    assert json.loads((out.parent / "report_summary.json").read_text())["missing"] == unscored
    assert pd.read_csv(out / "table4.csv")["frame_id"].tolist() == ["brick_0_000", "brick_0_001", "mean"]
    assert pd.read_csv(out / "table5.csv")["candidates"].notna().all()


def test_numeric_frame_ids_stay_text(tmp_path: Path) -> None:
    """Frame ids such as 000012 (numbered file names) must not become the integer 12."""
    from binpick.report.tables import read_configuration

    (tmp_path / "metrics.json").write_text(json.dumps({"frames_evaluated": 1}))
    pd.DataFrame({"frame_id": ["000012"], "has_ground_truth": [True]}).to_csv(tmp_path / "per_frame.csv", index=False)
    result = read_configuration(tmp_path / "per_frame.csv", tmp_path / "metrics.json", "final")
    assert result.per_frame["frame_id"].tolist() == ["000012"]
