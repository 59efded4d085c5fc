"""Every config composes against the schema; every stage takes any dataset through the same overrides."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import MissingMandatoryValue

from binpick.core.config import Config, DatasetConfig
from binpick.data.datasets import open_dataset
from binpick.data.sileane import SileaneDataset

PROJECT = Path(__file__).resolve().parents[1]
CONF = PROJECT / "conf"
DATASET_OPTIONS = sorted(p.stem for p in (CONF / "dataset").glob("*.yaml"))


def compose_config(overrides: list[str]) -> Config:
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return OmegaConf.to_object(compose(config_name="config", overrides=overrides))


@pytest.mark.parametrize("option", DATASET_OPTIONS)
def test_every_dataset_option_composes(option: str, tmp_path: Path) -> None:
    config = compose_config([f"dataset={option}", f"dataset.root={tmp_path}"])
    assert isinstance(config.dataset, DatasetConfig) and config.dataset.name == option
    assert config.dataset.format in ("sileane", "capture")


def test_default_config_is_the_embedded_synthetic_dataset() -> None:
    config = compose_config([])
    assert config.dataset.name == "synthetic_bricks" and config.dataset.root == "data/synthetic_bricks"


def test_params_yaml_selects_an_existing_dataset_option() -> None:
    params = yaml.safe_load((PROJECT / "params.yaml").read_text())
    assert params["dataset"]["name"] in DATASET_OPTIONS
    default = compose_config([f"dataset={params['dataset']['name']}"])
    assert params["dataset"]["root"] == default.dataset.root


def test_unknown_key_is_rejected_naming_it() -> None:
    with pytest.raises(ConfigCompositionException) as info:
        compose_config(["dataset.colour=red"])
    assert "colour" in str(info.value.__cause__ or info.value)


def test_root_must_be_given_for_user_datasets() -> None:
    with pytest.raises(MissingMandatoryValue, match="dataset.root"):
        compose_config(["dataset=sileane"])


def test_unknown_format_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown format 'hdf5'"):
        open_dataset(DatasetConfig(name="x", format="hdf5", root="."))


def test_open_dataset_dispatches_on_format(tiny_sileane: Path) -> None:
    assert isinstance(open_dataset(DatasetConfig("sileane", "sileane", str(tiny_sileane))), SileaneDataset)


@pytest.mark.parametrize("kind", ["sileane", "capture"])
def test_preview_stage_takes_any_dataset(kind: str, tiny_sileane: Path, tiny_capture: Path, tmp_path: Path) -> None:
    root = tiny_sileane if kind == "sileane" else tiny_capture
    workdir = tmp_path / "run"
    workdir.mkdir()
    result = subprocess.run(
        [sys.executable, str(PROJECT / "stages" / "preview.py"), f"dataset={kind}", f"dataset.root={root}"],
        cwd=workdir, capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads((workdir / "reports" / kind / "dataset_summary.json").read_text())
    assert summary["frames"] == 2
    assert summary["frames_with_ground_truth"] == (2 if kind == "sileane" else 1)
    assert (workdir / "reports" / kind / "dataset_preview.png").stat().st_size > 10_000


def test_preview_stage_reports_a_broken_dataset_clearly(tiny_sileane: Path, tmp_path: Path) -> None:
    (tiny_sileane / "depth" / "brick_0_001.PNG").write_bytes(b"")
    result = subprocess.run(
        [sys.executable, str(PROJECT / "stages" / "preview.py"), "dataset=sileane", f"dataset.root={tiny_sileane}"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )
    assert result.returncode != 0
    assert "brick_0_001.PNG: not a readable PNG" in result.stderr


def test_spread_frame_ids_includes_first_and_last() -> None:
    from binpick.data.datasets import spread_frame_ids

    ids = [f"f{i}" for i in range(30)]
    assert spread_frame_ids(ids, 4) == ["f0", "f10", "f19", "f29"]
    assert spread_frame_ids(ids[:2], 6) == ["f0", "f1"] and spread_frame_ids([], 3) == []
