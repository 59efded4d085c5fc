"""The regression guard: the default pipeline on a fresh clone of the project must not be worse
than the committed baseline (nightly: the whole default data); a planted regression fails,
naming the metric; results that are out of date are refused, naming the stale stages."""

import json
import sys
from pathlib import Path

import pandas as pd
import pytest

from binpick.report.regression import TOLERANCE, regressions
from tests.conftest import dvc, run
from tests.test_pipeline import edited, ran_stages, rerun, stale

FINAL = "conf/weights/final.yaml"
BASELINE = "baselines/synthetic_bricks_geometric.json"


def check(copy: Path):
    return run([sys.executable, "-m", "binpick.report.regression", "check"], copy)


def test_regressions_name_the_metric_and_the_amount() -> None:
    baseline = {"final/best.f1": 0.90, "final/best.iou": 0.85, "depth_only/best.f1": 0.36}
    current = {"final/best.f1": 0.80, "final/best.iou": 0.845, "depth_only/best.f1": 0.50}
    (line,) = regressions(current, baseline, TOLERANCE)
    assert line.startswith("final/best.f1: 0.8000, worse than the baseline 0.9000 by 0.1000")
    assert regressions({"final/best.f1": 0.9}, {"final/best.f1": 0.9, "final/best.iou": 0.8}, TOLERANCE) == [
        "final/best.iou: missing (baseline 0.8000)"
    ]


def test_default_pipeline_is_not_worse_than_the_baseline(full_pipeline_copy: Path) -> None:
    result = check(full_pipeline_copy)
    assert result.returncode == 0, result.stderr
    assert "within 0.01 of the baseline" in result.stdout


def test_stale_results_are_refused_naming_the_stale_stages(pipeline_copy: Path) -> None:
    text = (pipeline_copy / FINAL).read_text()
    with edited(pipeline_copy, FINAL, text.replace("area: 5", "area: 0")):
        result = check(pipeline_copy)
        assert result.returncode == 2
        assert "stale stage(s): config" in result.stderr and "run `dvc repro` first" in result.stderr


def test_a_planted_regression_fails_naming_the_metric(pipeline_copy: Path) -> None:
    """The guard's mechanism, on the small default data against a baseline of its own
    (`regression update`); the committed baseline is checked on the whole data (nightly)."""
    baseline_file = pipeline_copy / BASELINE
    committed = baseline_file.read_bytes()
    try:
        update = run([sys.executable, "-m", "binpick.report.regression", "update"], pipeline_copy)
        assert update.returncode == 0, update.stderr
        assert check(pipeline_copy).returncode == 0
        baseline = json.loads(baseline_file.read_text())
        text = (pipeline_copy / FINAL).read_text()
        with rerun(pipeline_copy, FINAL, text.replace("area: 5", "area: 0")):
            repro = dvc("repro", cwd=pipeline_copy)
            assert repro.returncode == 0, repro.stderr[-3000:]
            # area 0 changes the chosen masks of final: the trial stage (its poses and trials) reruns
            assert ran_stages(repro.stdout) == {"config", "score", "trial", "report"}
            result = check(pipeline_copy)
            assert result.returncode == 1
            assert "final/best.f1:" in result.stderr and "worse than the baseline" in result.stderr
            table = pd.read_csv(pipeline_copy / "reports" / "synthetic_bricks" / "tables" / "table11.csv")
            table = table.set_index("configuration")
            assert table.loc["final", "f1"] < baseline["final/best.f1"] - 0.01  # the report shows the change
            assert table.loc["depth_only", "f1"] == pytest.approx(baseline["depth_only/best.f1"])
        assert stale(pipeline_copy) == set()
        assert check(pipeline_copy).returncode == 0
    finally:
        baseline_file.write_bytes(committed)
