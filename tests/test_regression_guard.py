"""The regression guard: the default pipeline rerun on a clean copy of the project must not
be worse than the committed baseline; a planted regression must fail, naming the metric."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from binpick.report.regression import TOLERANCE, regressions

PROJECT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def test_regressions_name_the_metric_and_the_amount() -> None:
    baseline = {"final/best.f1": 0.90, "final/best.iou": 0.85, "depth_only/best.f1": 0.36}
    current = {"final/best.f1": 0.80, "final/best.iou": 0.845, "depth_only/best.f1": 0.50}
    (line,) = regressions(current, baseline, TOLERANCE)
    assert line.startswith("final/best.f1: 0.8000, worse than the baseline 0.9000 by 0.1000")
    assert regressions({"final/best.f1": 0.9}, {"final/best.f1": 0.9, "final/best.iou": 0.8}, TOLERANCE) == [
        "final/best.iou: missing (baseline 0.8000)"]


def run(command: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ['PATH']}")
    return subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=1200)


@pytest.fixture(scope="module")
def clean_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The project's tracked and unignored files, without any generated output, and `dvc repro` run in it."""
    listing = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=PROJECT, capture_output=True, text=True)
    assert listing.returncode == 0, f"the regression guard copies the project's git files: {listing.stderr.strip()}"
    copy = tmp_path_factory.mktemp("clean") / "project"
    for name in listing.stdout.splitlines():
        if (PROJECT / name).is_file():
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(PROJECT / name, copy / name)
    assert run([str(BIN / "dvc"), "config", "--local", "core.no_scm", "true"], copy).returncode == 0
    result = run([str(BIN / "dvc"), "repro"], copy)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return copy


def test_default_pipeline_is_not_worse_than_the_baseline(clean_copy: Path) -> None:
    result = run([sys.executable, "-m", "binpick.report.regression", "check"], clean_copy)
    assert result.returncode == 0, result.stderr
    assert "within 0.01 of the baseline" in result.stdout


def test_a_planted_regression_fails_naming_the_metric(clean_copy: Path) -> None:
    weights = clean_copy / "conf" / "weights" / "final.yaml"
    weights.write_text(weights.read_text().replace("area: 5", "area: 0"))
    repro = run([str(BIN / "dvc"), "repro"], clean_copy)
    assert repro.returncode == 0, repro.stderr[-3000:]
    assert "Running stage 'score@final'" in repro.stdout and "Running stage 'report'" in repro.stdout
    assert "Running stage 'masks'" not in repro.stdout
    assert "Running stage 'score@depth_only'" not in repro.stdout
    check = run([sys.executable, "-m", "binpick.report.regression", "check"], clean_copy)
    assert check.returncode == 1
    assert "final/best.f1:" in check.stderr and "worse than the baseline" in check.stderr
    table = pd.read_csv(clean_copy / "reports" / "synthetic_bricks" / "table11.csv").set_index("configuration")
    baseline = json.loads((PROJECT / "baselines" / "synthetic_bricks_geometric.json").read_text())
    assert table.loc["final", "f1"] < baseline["final/best.f1"] - 0.01  # the report shows the change
    assert table.loc["depth_only", "f1"] == pytest.approx(baseline["depth_only/best.f1"])
