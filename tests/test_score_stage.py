"""The score stage end to end on a dataset the test writes: masks -> features -> score, by hand
(Hydra app: sweeps into separate folders, inline overrides) and as the DVC stage runs it
(params.yaml), and a features table from another proposer."""

import json
from pathlib import Path

import pandas as pd
import pytest
import yaml
from omegaconf import OmegaConf

from binpick.core.compose import compose_conf
from tests.conftest import PROJECT, stage

pytestmark = pytest.mark.stage  # every test runs the stage scripts


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str]]:
    """A working folder with the synthetic generator's output (3 scenes) and its features table."""
    work = tmp_path_factory.mktemp("pipeline")
    data = ["dataset=synthetic_bricks", f"synth.out_dir={work / 'bricks'}"]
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
    result = stage(
        "score",
        "-m",
        *data,
        "weights=depth_only,final",
        "filter=none,sam_confidence",
        "hydra.sweep.dir=sweep",
        cwd=work,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    folders = sorted(p.parent.name for p in (work / "sweep").glob("*/metrics.json"))
    assert len(folders) == 4
    combos = {tuple(sorted(yaml.safe_load(p.read_text()))) for p in (work / "sweep").glob("*/.hydra/overrides.yaml")}
    assert {tuple(o for o in c if not o.startswith(("dataset", "synth"))) for c in combos} == {
        (f"filter={f}", f"weights={w}") for w in ("depth_only", "final") for f in ("none", "sam_confidence")
    }
    metrics = [json.loads(p.read_text()) for p in (work / "sweep").glob("*/metrics.json")]
    assert all(set(m) >= {"best", "topmost", "frames_evaluated"} and "weights" not in m for m in metrics)
    assert len({m["best"]["f1"] for m in metrics}) > 1


def test_a_bad_job_of_a_sweep_is_reported_the_others_run_and_the_sweep_fails(workdir) -> None:
    """As Hydra runs any sweep whose job fails: every job runs, the status is non-zero."""
    work, data = workdir
    result = stage("score", "-m", *data, "weights=final", "weights.border=-1,8", "hydra.sweep.dir=bad", cwd=work)
    assert result.returncode == 1
    assert "score: error: config value weights.border: must be finite and >= 0, got -1" in result.stderr
    ran = [p.parent.name for p in (work / "bad").glob("*/metrics.json")]
    assert len(ran) == 1 and ran[0].startswith("1_") and "weights.border=8" in ran[0]  # the job after the bad one


def test_inline_weight_override_is_used(workdir) -> None:
    work, data = workdir
    for border in (8, 10):
        result = stage(
            "score", *data, "weights=final", f"weights.border={border}", f"hydra.run.dir=out/border{border}", cwd=work
        )
        assert result.returncode == 0, result.stderr[-2000:]
        assert (
            yaml.safe_load((work / f"out/border{border}/.hydra/config.yaml").read_text())["weights"]["border"] == border
        )
        frames = pd.read_csv(work / f"out/border{border}/per_frame.csv")
        assert (frames["best_border_weighted"] == border * frames["best_border_term"]).all()


def test_features_from_another_proposer_configuration_are_refused(workdir) -> None:
    work, data = workdir
    result = stage("score", *data, "proposals.nms_iou=0.5", "hydra.run.dir=out/other", cwd=work)
    assert result.returncode != 0
    assert "geometric.parquet: made by another proposer configuration" in result.stderr


def test_negative_weight_is_refused(workdir) -> None:
    work, data = workdir
    result = stage("score", *data, "weights.area=-5", "hydra.run.dir=out/neg", cwd=work)
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "score: error: config value weights.area: must be finite and >= 0, got -5.0" in result.stderr


@pytest.mark.parametrize(
    "name, arguments",
    [("score", ["weights=final"]), ("tune", ["--cross-validate"])],
)
def test_a_missing_features_table_ends_the_run_in_one_line(name: str, arguments: list[str], tmp_path: Path) -> None:
    """By hand (a Hydra app) or as DVC runs it: bad input is one line, not a traceback."""
    if arguments == ["--cross-validate"]:
        (tmp_path / "params.yaml").write_text(OmegaConf.to_yaml(compose_conf([], conf_dir=PROJECT / "conf")))
    result = stage(name, *arguments, cwd=tmp_path)
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if "error" in line.lower() or "Traceback" in line]
    assert errors == [
        f"{name}: error: data/features/synthetic_bricks/geometric.parquet: no features file; run the features stage"
    ]


def test_the_dvc_stage_scores_every_configuration_of_params_yaml(workdir) -> None:
    """Each configuration with its own weights, the runs without the pre-filter with every
    proposal a candidate, and the chosen masks apart, for the trial stage's poses; then the episodes and
    the cell shift (one scene each here, the tune stage's weights not tuned on 3 scenes)."""
    work, data = workdir
    small = ["synth.n_scenes=3", "episodes.scenes=1", "cell_shift.scenes=1"]
    params = OmegaConf.merge(
        compose_conf([*data, *small], conf_dir=PROJECT / "conf"), {"configurations": {"final": {"border": 4}}}
    )
    params.cell_shift.settings = {"home": {}, "clutter_2": params.cell_shift.settings.clutter_2}
    (work / "params.yaml").write_text(OmegaConf.to_yaml(params))
    for arguments in (("tune", "--cross-validate"), ("score", "--pipeline")):
        result = stage(*arguments, cwd=work)
        assert result.returncode == 0, result.stderr[-2000:]
    shift = pd.read_csv(work / "results/cell_shift/geometric/frames.csv")
    assert sorted(set(shift["setting"])) == ["clutter_2", "home"] and set(shift["configuration"]) == set(
        params.configurations
    )  # no `tuned` row: the tune stage wrote why it did not tune
    for name in params.episodes.configurations:
        summary = json.loads((work / "results/bin_clearing/metrics/geometric" / f"{name}.json").read_text())
        assert summary["episodes"] == 1 and summary["attempts"] >= 1
    results = work / "results/synthetic_bricks/geometric"
    frames = pd.read_csv(results / "score/final/per_frame.csv")
    assert (frames["best_border_weighted"] == 4 * frames["best_border_term"]).all()
    depth_only = pd.read_csv(results / "score/depth_only/per_frame.csv")
    assert (depth_only["best_border_weighted"] == 0).all()
    assert sorted(p.stem for p in (results / "chosen").glob("*.csv")) == sorted(params.configurations)
    written = json.loads((results / "score/configurations.json").read_text())  # what the report and cell shift read
    assert list(written) == list(params.configurations) and written["final"]["border"] == 4
    chosen = pd.read_csv(results / "chosen/final.csv")
    assert chosen["best_mask_id"].tolist() == frames["best_mask_id"].tolist()
    unfiltered = json.loads((results / "metrics/score/without_prefilter/final.json").read_text())
    filtered = json.loads((results / "metrics/score/final.json").read_text())
    assert unfiltered["candidates"] > filtered["candidates"]  # every proposal a candidate


def test_an_unknown_configuration_of_the_episodes_ends_the_dvc_stage_in_one_line(tmp_path: Path) -> None:
    """`episodes.configurations` is checked against `configurations` when params.yaml is read."""
    params = compose_conf(["episodes.configurations=[final,tuned]"], conf_dir=PROJECT / "conf")
    (tmp_path / "params.yaml").write_text(OmegaConf.to_yaml(params))
    result = stage("score", "--pipeline", cwd=tmp_path)
    assert result.returncode == 2, result.stderr[-2000:]
    errors = [line for line in result.stderr.splitlines() if "error" in line.lower() or "Traceback" in line]
    assert len(errors) == 1 and errors[0].startswith(
        "score: error: config value episodes.configurations: 'tuned' is not a key of configurations ['depth_only', "
    )
