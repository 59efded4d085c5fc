"""The report: bootstrap intervals, Table 11 with gaps, and the report stage end to end."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from binpick.report.tables import ConfigurationResult, bootstrap_mean, display_table, table1, table11, TABLE11_METRICS

PROJECT = Path(__file__).resolve().parents[1]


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


def metrics(evaluated: int) -> dict:
    return {"frames_evaluated": evaluated, "frames_no_candidate": 0}


def test_table11_marks_a_missing_configuration_and_keeps_the_rest() -> None:
    results = [ConfigurationResult("depth_only", None, None),
               ConfigurationResult("final", metrics(3), per_frame([0.9, 0.8, 1.0], [True] * 3))]
    table = table11(results, 500, 0)
    assert table["configuration"].tolist() == ["depth_only", "final", "topmost mask"]
    assert table["missing"].tolist() == [True, False, False]
    assert table.loc[1, "f1"] == pytest.approx(0.9) and table.loc[2, "f1"] == pytest.approx(0.45)
    shown = display_table(table, "configuration", TABLE11_METRICS, ["frames_evaluated"])
    assert shown.loc[0, "f1"] == "missing" and shown.loc[1, "f1"].startswith("0.900 [")


def test_zero_evaluated_frames_give_undefined_intervals_not_zero() -> None:
    results = [ConfigurationResult("final", metrics(0), per_frame([0.0, 0.0], [False, False]))]
    table = table11(results, 500, 0)
    assert np.isnan(table.loc[0, "f1"]) and np.isnan(table.loc[0, "f1_low"])
    shown = display_table(table, "configuration", TABLE11_METRICS, ["frames_evaluated"])
    assert shown.loc[0, "f1"] == "undefined" and shown.loc[0, "frames_evaluated"] == 0


def test_empty_per_frame_table_renders_undefined() -> None:
    empty = per_frame([], []).reindex(columns=per_frame([1.0], [True]).columns)
    table = table11([ConfigurationResult("final", metrics(0), empty)], 100, 0)
    assert np.isnan(table.loc[0, "iou"])
    assert table1(pd.DataFrame(columns=["frame_id", "visible_fraction", "iou", "precision", "recall", "f1"]),
                  0.5, 100, 0)["iou"].isna().all()


def stage(name: str, *overrides: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(PROJECT / "stages" / f"{name}.py"), *overrides],
                          cwd=cwd, capture_output=True, text=True, timeout=300)


def test_report_stage_end_to_end_with_a_missing_configuration(tmp_path: Path) -> None:
    data = ["dataset=synthetic_bricks", f"dataset.root={tmp_path / 'bricks'}"]
    for name, extra in (("synth", ["synth.n_scenes=2"]), ("masks", []), ("proposal_quality", []), ("features", [])):
        result = stage(name, *data, *extra, cwd=tmp_path)
        assert result.returncode == 0, result.stderr[-2000:]
    for weights in ("depth_only", "final"):
        result = stage("score", *data, f"weights={weights}",
                       f"hydra.run.dir=results/synthetic_bricks/geometric/{weights}", cwd=tmp_path)
        assert result.returncode == 0, result.stderr[-2000:]
    result = stage("report", *data, "report.configurations=[depth_only,depth_var,final]", "report.overlay_frames=2",
                   "report.bootstrap_resamples=200", cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    out = tmp_path / "reports" / "synthetic_bricks"
    page = (out / "README.md").read_text()
    assert "**Missing results** for configuration(s) `depth_var`" in page
    for figure in ("metrics.png", "overlays.png", "ranked_candidates.png", "border_distance.png"):
        assert f"](figures/{figure})" in page and (out / "figures" / figure).stat().st_size > 10_000
    table = pd.read_csv(out / "table11.csv")
    assert table["configuration"].tolist() == ["depth_only", "depth_var", "final", "topmost mask"]
    assert table["missing"].tolist() == [False, True, False, False]
    assert "\\begin{tabular}" in (out / "table11.tex").read_text()
    assert json.loads((out / "report_summary.json").read_text())["missing"] == ["depth_var"]
