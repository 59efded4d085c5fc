"""Structured configs (the schema behind `conf/`), registered with Hydra's ConfigStore.

`conf/config.yaml` lists `config_schema` first in its defaults, so every composed config
is checked against these dataclasses: an unknown key or a value of the wrong type is
rejected by Hydra with a message naming the key.
"""

from dataclasses import dataclass, field
from typing import Any, Optional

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
class ReportConfig:
    """The report stage (conf/report/default.yaml)."""

    configurations: list[str] = MISSING  # weight configurations scored by the pipeline, in table order
    overlay_configuration: str = "final"
    overlay_frames: int = 6
    ranked_configuration: str = "final"
    bootstrap_resamples: int = 2000
    seed: int = 0


@dataclass
class Config:
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    # One of the backends' schemas (GeometricConfig, SamConfig, SamPromptedConfig), picked by
    # its `backend` key and checked by `binpick.proposals.build_proposer`.
    proposals: Any = MISSING
    synth: SynthConfig = field(default_factory=SynthConfig)
    preview: PreviewConfig = field(default_factory=PreviewConfig)
    report: ReportConfig = field(default_factory=ReportConfig)


@dataclass
class WeightsConfig:
    """Weights of the per-mask terms (the thesis's weight configurations); all required."""

    depth: float = MISSING
    var: float = MISSING
    area: float = MISSING
    shape: float = MISSING
    border: float = MISSING
    sam_iou: float = MISSING
    sam_stability: float = MISSING


@dataclass
class FilterConfig:
    """The pre-filter on the proposer's confidence: keep masks strictly above each threshold (null: no filter)."""

    predicted_iou_above: Optional[float] = None
    stability_score_above: Optional[float] = None


@dataclass
class AreaConfig:
    """Which area penalty the score uses: "range" (2-5 %), "upper_limit" (> 15 %) or "gt_relative"."""

    mode: str = "range"


@dataclass
class ScoreOutputConfig:
    ranked_frame: Optional[str] = None  # frame of the ranked-candidates view; null = the first frame
    top_k: int = 10  # candidates in the ranked view


@dataclass
class ScoreConfig:
    """Primary config of `stages/score.py` (conf/score.yaml)."""

    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    proposals: Any = MISSING
    weights: WeightsConfig = field(default_factory=WeightsConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    area: AreaConfig = field(default_factory=AreaConfig)
    output: ScoreOutputConfig = field(default_factory=ScoreOutputConfig)


ConfigStore.instance().store(name="config_schema", node=Config)
ConfigStore.instance().store(name="score_schema", node=ScoreConfig)
