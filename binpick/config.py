"""Structured configs (the schema behind `conf/`), registered with Hydra's ConfigStore.

`conf/config.yaml` lists `config_schema` first in its defaults, so every composed config
is checked against these dataclasses: an unknown key or a value of the wrong type is
rejected by Hydra with a message naming the key.
"""

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from binpick.synth import SynthConfig


@dataclass
class DatasetConfig:
    """Which frames to read: `format` picks the loader, `root` the folder."""

    name: str = MISSING  # the conf/dataset option, also names output folders
    format: str = MISSING  # "sileane" or "capture"
    root: str = MISSING  # dataset folder, relative to the project root or absolute


@dataclass
class PreviewConfig:
    n_frames: int = 4  # frames shown in the dataset preview image


@dataclass
class Config:
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    # One of the backends' schemas (GeometricConfig, SamConfig, SamPromptedConfig), picked by
    # its `backend` key and checked by `binpick.proposals.build_proposer`.
    proposals: Any = MISSING
    synth: SynthConfig = field(default_factory=SynthConfig)
    preview: PreviewConfig = field(default_factory=PreviewConfig)


ConfigStore.instance().store(name="config_schema", node=Config)
