"""Every config composes against the schema and its ranges; params.yaml is the composition of
conf/; every stage takes any dataset through the same overrides."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, MissingMandatoryValue, ValidationError

from binpick.core import compose
from binpick.core.compose import (
    INTERPOLATED_KEYS,
    ParamsRecomposed,
    checked_config,
    compose_conf,
    composed_container,
    load_params,
    merge_conf_edit,
    params_text,
    refresh_params,
    to_config,
)
from binpick.core.config import DATASET_FORMATS, PROPOSAL_SCHEMAS, ConfigValueError, DatasetConfig
from binpick.data.datasets import open_dataset
from binpick.data.sileane import SileaneDataset
from binpick.scoring.scorer import WEIGHT_NAMES
from tests.conftest import PROJECT, THESIS_CONFIGURATIONS, composed

CONF = PROJECT / "conf"


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


@pytest.mark.parametrize("option", options("dataset"))
def test_every_dataset_option_composes(option: str, tmp_path: Path) -> None:
    config = composed(f"dataset={option}", f"dataset.root={tmp_path}")
    assert isinstance(config.dataset, DatasetConfig) and config.dataset.name == option
    assert config.dataset.format in DATASET_FORMATS


@pytest.mark.parametrize("option", options("proposals"))
def test_every_proposals_option_composes_into_its_schema(option: str) -> None:
    config = composed(f"proposals={option}")
    assert type(config.proposals) is PROPOSAL_SCHEMAS[option] and config.proposals.backend == option


@pytest.mark.parametrize(("group", "option"), [(g, o) for g in ("filter", "area", "weights") for o in options(g)])
def test_every_scoring_option_composes(group: str, option: str) -> None:
    if group == "weights":
        config = to_config(compose_conf([f"weights={option}"], "score", CONF))
        assert config.weights == config.configurations[option]
    else:
        assert composed(f"{group}={option}") is not None


def test_params_yaml_is_the_composition_of_conf_byte_for_byte() -> None:
    """DVC's Hydra integration writes params.yaml exactly as `params_text(compose_conf())`."""
    assert (PROJECT / "params.yaml").read_text() == params_text(compose_conf(conf_dir=CONF))


def test_default_config_is_the_embedded_synthetic_dataset() -> None:
    config = load_params(PROJECT / "params.yaml")
    assert config.dataset.name == "synthetic_bricks" and config.dataset.root == "data/synthetic_bricks"
    assert list(config.configurations) == [*THESIS_CONFIGURATIONS, "final_occlusion_separation", "final_metric_area"]


def test_unknown_key_is_rejected_naming_it() -> None:
    with pytest.raises(ConfigKeyError, match="colour"):
        composed("+dataset.colour=red")
    with pytest.raises(ConfigKeyError, match="bogus"):
        composed("+configurations.final.bogus=1")
    with pytest.raises(ConfigKeyError, match="colour"):
        composed("+proposals.colour=1")
    with pytest.raises(ConfigKeyError, match="bogus"):
        to_config(compose_conf(["+weights.bogus=1"], "score", CONF))  # a manual score run


def test_wrong_type_is_rejected_naming_it() -> None:
    with pytest.raises(ValidationError, match="nms_iou"):
        composed("proposals.nms_iou=high")


def test_root_must_be_given_for_user_datasets() -> None:
    with pytest.raises(MissingMandatoryValue, match="root"):
        composed("dataset=sileane")


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("dataset.name=../../../x", "dataset.name"),
        ("dataset.name=a/b", "dataset.name"),
        ("proposals.thresholds=[]", "proposals.thresholds"),
        ("proposals.thresholds=[0.5,1.5]", "proposals.thresholds"),
        ("proposals.nms_iou=-1", "proposals.nms_iou"),
        ("output.top_k=-1", "output.top_k"),
        ("preview.n_frames=0", "preview.n_frames"),
        ("filter.predicted_iou_above=1.5", "filter.predicted_iou_above"),
        ("filter.stability_score_above=nan", "filter.stability_score_above"),
        ("configurations.final.border=-2", "weights.border"),
        ("configurations.final.depth=inf", "weights.depth"),
        ("area.mode=bigness", "area.mode"),
        ("report.overlay_configuration=nonexistent", "report.overlay_configuration"),
        ("report.bootstrap_resamples=0", "report.bootstrap_resamples"),
        ("synth.n_scenes=0", "synth.n_scenes"),
        ("dataset.masks_on_depth_only=true", "dataset.masks_on_depth_only"),  # the default data is not a capture
        ("proposals=sam", None),  # valid: checkpoint null is the SAM loader's own clear error
    ],
)
def test_out_of_range_values_are_refused_at_composition_naming_the_key(override: str, key: str | None) -> None:
    if key is None:
        assert composed(override).proposals.checkpoint is None
        return
    with pytest.raises(ConfigValueError, match=f"config value {key.replace('.', '[.]')}"):
        composed(override)


def test_unknown_backend_is_refused() -> None:
    with pytest.raises((ConfigCompositionException, ConfigValueError)):
        composed("proposals.backend=magic")


def test_pipeline_checkpoint_must_lie_under_models(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    params = OmegaConf.merge(
        compose_conf(["proposals=sam"], conf_dir=CONF), {"proposals": {"checkpoint": "/x/sam.pth"}}
    )
    (tmp_path / "params.yaml").write_text(OmegaConf.to_yaml(params))
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigValueError, match="outside models/"):
        load_params(tmp_path / "params.yaml")
    params.proposals.checkpoint = "models/sam_vit_b_01ec64.pth"
    (tmp_path / "params.yaml").write_text(OmegaConf.to_yaml(params))
    assert load_params(tmp_path / "params.yaml").proposals.checkpoint == "models/sam_vit_b_01ec64.pth"


def test_conf_edit_is_merged_into_params_keeping_values_set_on_purpose() -> None:
    before = {"filter": {"iou": 0.8, "stab": 0.9}, "weights": {"final": {"border": 10}}, "gone": 1}
    after = {"filter": {"iou": 0.7, "stab": 0.9}, "weights": {"final": {"border": 10}, "new": {"border": 1}}}
    params = {"filter": {"iou": 0.8, "stab": 0.5}, "weights": {"final": {"border": 8}}, "gone": 1}
    assert merge_conf_edit(before, after, params) == {
        "filter": {"iou": 0.7, "stab": 0.5},
        "weights": {"final": {"border": 8}, "new": {"border": 1}},
    }
    assert merge_conf_edit(before, after, before) == after


@pytest.mark.parametrize("composed_before", [True, False])
def test_refresh_keeps_experiment_overrides_and_carries_conf_edits(
    composed_before: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """params.yaml as `dvc exp run -S filter=none` wrote it survives the config stage, with and
    without a record of what conf/ composed to before (a fresh clone has none)."""
    monkeypatch.chdir(PROJECT)
    params, composed_path = tmp_path / "params.yaml", tmp_path / "conf_composed.yaml"
    old_conf = ["report.seed=1"] if composed_before else []  # conf/ had another seed when params.yaml was composed
    params.write_text(params_text(compose_conf(["filter=none", *old_conf])))
    if composed_before:
        composed_path.write_text(params_text(compose_conf(old_conf)))
    changed = refresh_params(params, composed_path)
    assert load_params(params).filter.predicted_iou_above is None
    assert changed == (["report.seed"] if composed_before else [])
    assert composed_path.read_text() == params_text(compose_conf())


def test_a_composition_and_a_checked_config_come_from_the_store_until_a_conf_file_or_the_config_changes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("BINPICK_CACHE_DIR", str(tmp_path / "store"))
    conf = tmp_path / "conf"
    shutil.copytree(CONF, conf)
    first = composed_container(conf)
    assert first == OmegaConf.to_container(compose_conf(conf_dir=conf))
    real_compose, real_check = compose.compose_conf, compose.to_config
    monkeypatch.setattr(compose, "compose_conf", lambda **kwargs: pytest.fail("composed again"))
    assert composed_container(conf) == first
    report = conf / "report" / "default.yaml"
    report.write_text(report.read_text().replace("seed: 0", "seed: 7"))
    monkeypatch.setattr(compose, "compose_conf", real_compose)
    edited = composed_container(conf)
    assert edited["report"]["seed"] == 7 and {**edited, "report": first["report"]} == first
    seed_file = conf / "synth" / "default.yaml"  # a value from the environment: its value is in the key
    seed_file.write_text(seed_file.read_text().replace("seed: 0", "seed: ${oc.env:BINPICK_TEST_SEED}"))
    for seed in ("3", "4"):
        monkeypatch.setenv("BINPICK_TEST_SEED", seed)
        assert composed_container(conf)["synth"]["seed"] == seed
    checked = checked_config(first)
    monkeypatch.setattr(compose, "to_config", lambda cfg: pytest.fail("checked again"))
    assert checked_config(first) == checked == real_check(first)
    monkeypatch.setattr(compose, "to_config", real_check)
    bad = {**first, "report": {**first["report"], "bootstrap_resamples": "many"}}
    for _ in range(2):  # refused each time: a config that fails its checks is not kept
        with pytest.raises(ValidationError, match="bootstrap_resamples"):
            checked_config(bad)


def test_the_keys_dvc_yaml_interpolates_are_the_ones_the_config_stage_watches() -> None:
    """Stage names and paths come from them."""
    used = set(re.findall(r"\$\{([\w.]+)\}", (PROJECT / "dvc.yaml").read_text())) - {"item"}
    assert used == set(INTERPOLATED_KEYS)


def test_a_conf_edit_of_an_interpolated_key_stops_the_running_repro(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """DVC resolved dvc.yaml's stage list and paths before the config stage ran: it must start again."""
    monkeypatch.chdir(PROJECT)
    params, composed_path = tmp_path / "params.yaml", tmp_path / "conf_composed.yaml"
    old_conf = ["synth.out_dir=data/other_bricks"]  # the generator's folder when params.yaml was composed
    params.write_text(params_text(compose_conf(old_conf)))
    composed_path.write_text(params_text(compose_conf(old_conf)))
    with pytest.raises(ParamsRecomposed, match="synth.out_dir"):
        refresh_params(params, composed_path)
    assert load_params(params).synth.out_dir == compose_conf().synth.out_dir  # written before it stops


def test_unknown_format_is_refused_and_every_format_has_a_loader() -> None:
    from binpick.data.datasets import LOADERS

    with pytest.raises(ConfigValueError, match="config value dataset.format: must be one of"):
        DatasetConfig(name="x", format="hdf5", root=".", scenes=[], masks_on_depth_only=False, models=".")
    assert tuple(LOADERS) == DATASET_FORMATS


def test_open_dataset_dispatches_on_format(tiny_sileane: Path) -> None:
    assert isinstance(
        open_dataset(DatasetConfig("sileane", "sileane", str(tiny_sileane), [], False, str(tiny_sileane))),
        SileaneDataset,
    )


@pytest.mark.stage
@pytest.mark.parametrize("kind", ["sileane", "capture"])
def test_preview_stage_takes_any_dataset(kind: str, tiny_sileane: Path, tiny_capture: Path, tmp_path: Path) -> None:
    root = tiny_sileane if kind == "sileane" else tiny_capture
    workdir = tmp_path / "run"
    workdir.mkdir()
    result = subprocess.run(
        [sys.executable, str(PROJECT / "stages" / "preview.py"), f"dataset={kind}", f"dataset.root={root}"],
        cwd=workdir,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((workdir / "reports" / kind / "dataset_summary.json").read_text())
    assert summary["frames"] == 2
    assert summary["frames_with_ground_truth"] == (2 if kind == "sileane" else 1)
    assert (workdir / "reports" / kind / "dataset_preview.png").stat().st_size > 10_000


@pytest.mark.stage
def test_preview_stage_reports_a_broken_dataset_clearly(tiny_sileane: Path, tmp_path: Path) -> None:
    (tiny_sileane / "depth" / "brick_0_001.PNG").write_bytes(b"")
    result = subprocess.run(
        [sys.executable, str(PROJECT / "stages" / "preview.py"), "dataset=sileane", f"dataset.root={tiny_sileane}"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode != 0
    assert "brick_0_001.PNG: not a readable PNG" in result.stderr
    assert not (tmp_path / "reports" / "sileane" / "dataset_summary.json").exists()


def test_spread_frame_ids_includes_first_and_last() -> None:
    from binpick.data.datasets import spread_frame_ids

    ids = [f"f{i}" for i in range(30)]
    assert spread_frame_ids(ids, 4) == ["f0", "f10", "f19", "f29"]
    assert spread_frame_ids(ids[:2], 6) == ["f0", "f1"] and spread_frame_ids([], 3) == []


def test_every_weight_zero_is_refused_naming_why() -> None:
    zero = [f"configurations.final.{name}=0" for name in WEIGHT_NAMES]
    with pytest.raises(ConfigValueError, match="every weight is 0: every mask would score 0"):
        composed(*zero)
    assert composed(*zero[1:]).configurations["final"].depth == 30  # one weight left: a ranking


def test_a_name_too_long_for_a_file_name_is_refused_before_any_file_is_written() -> None:
    with pytest.raises(ConfigValueError, match="config value dataset.name: a name of 300 characters is too long"):
        composed("dataset.name=" + "a" * 300)
    assert composed("dataset.name=" + "a" * 100).dataset.name == "a" * 100


def test_a_file_the_system_will_not_write_ends_a_stage_in_one_line_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from binpick.core.compose import bad_input_in_one_line
    from binpick.core.files import write_atomically

    (tmp_path / "cache").write_text("a file where the cache folder should be")
    with pytest.raises(SystemExit) as exit_info, bad_input_in_one_line("masks"):
        write_atomically(tmp_path / "cache" / "frame.json", b"{}")
    assert exit_info.value.code == 1
    err = capsys.readouterr().err  # the system's words: "File exists" (mkdir of the file's folder)
    assert err.startswith(f"masks: error: {tmp_path / 'cache'}: ") and err.count("\n") == 1
    with pytest.raises(ValueError), bad_input_in_one_line("masks"):  # a bug keeps its traceback
        raise ValueError("a bug")
