"""The score stage end to end on a dataset the test writes: masks -> features -> score,
sweeps into separate folders, inline overrides, and a features table from another proposer."""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

PROJECT = Path(__file__).resolve().parents[1]


def stage(name: str, *overrides: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(PROJECT / "stages" / f"{name}.py"), *overrides],
                          cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str]]:
    """A working folder with the synthetic generator's output (3 scenes) and its features table."""
    work = tmp_path_factory.mktemp("pipeline")
    data = ["dataset=synthetic_bricks", f"dataset.root={work / 'bricks'}"]
    for name, extra in (("synth", ["synth.n_scenes=3"]), ("masks", []), ("features", [])):
        result = stage(name, *data, *extra, cwd=work)
        assert result.returncode == 0, result.stderr[-2000:]
    return work, data


def test_depth_only_best_mask_is_the_topmost_on_every_frame(workdir) -> None:
    work, data = workdir
    result = stage("score", *data, "weights=depth_only", "hydra.run.dir=out/depth_only", cwd=work)
    assert result.returncode == 0, result.stderr[-2000:]
    frames = pd.read_csv(work / "out/depth_only/per_frame.csv")
    assert len(frames) == 3 and (frames["best_mask_id"] == frames["topmost_mask_id"]).all()
    metrics = json.loads((work / "out/depth_only/metrics.json").read_text())
    assert metrics["best"] == metrics["topmost"] and metrics["frames_evaluated"] == 3
    ranked = pd.read_csv(work / "out/depth_only/ranked_candidates.csv")
    assert ranked["score"].is_monotonic_increasing and ranked.iloc[0]["mask_id"] == frames.iloc[0]["best_mask_id"]


def test_sweep_writes_each_combination_to_its_own_folder(workdir) -> None:
    work, data = workdir
    result = stage("score", "-m", *data, "weights=depth_only,final", "filter=none,sam_confidence",
                   "hydra.sweep.dir=sweep", cwd=work)
    assert result.returncode == 0, result.stderr[-2000:]
    folders = sorted(p.parent.name for p in (work / "sweep").glob("*/metrics.json"))
    assert len(folders) == 4
    combos = {(m["weights_name"], m["filter"]) for m in
              (json.loads(p.read_text()) for p in (work / "sweep").glob("*/metrics.json"))}
    assert combos == {(w, f) for w in ("depth_only", "final") for f in ("none", "sam_confidence")}


def test_inline_weight_override_is_used(workdir) -> None:
    work, data = workdir
    result = stage("score", *data, "weights=final", "weights.border=8", "hydra.run.dir=out/border8", cwd=work)
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads((work / "out/border8/metrics.json").read_text())["weights"]["border"] == 8


def test_features_from_another_proposer_configuration_are_refused(workdir) -> None:
    work, data = workdir
    result = stage("score", *data, "proposals.nms_iou=0.5", "hydra.run.dir=out/other", cwd=work)
    assert result.returncode != 0
    assert "geometric.parquet: made by another proposer configuration" in result.stderr


def test_negative_weight_is_refused(workdir) -> None:
    work, data = workdir
    result = stage("score", *data, "weights.area=-5", "hydra.run.dir=out/neg", cwd=work)
    assert result.returncode != 0 and "weights.area=-5.0" in result.stderr
