"""Stage `synth`: write the synthetic bricks dataset (Siléane format) to `dataset.root`.

Run from the project root: `python stages/synth.py` (Hydra overrides allowed, e.g.
`synth.n_scenes=5`). Only `dataset=synthetic_bricks` is accepted: the stage replaces the
content of the dataset folder.
"""

import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from binpick.config import DatasetConfig
from binpick.synth import SynthConfig, generate_dataset

logger = logging.getLogger(__name__)

DATASET_NAME = "synthetic_bricks"


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> None:
    dataset: DatasetConfig = OmegaConf.to_object(cfg.dataset)
    synth: SynthConfig = OmegaConf.to_object(cfg.synth)
    if dataset.name != DATASET_NAME:
        raise ValueError(
            f"the synth stage writes the '{DATASET_NAME}' dataset, but dataset={dataset.name} is selected; "
            f"run it with dataset={DATASET_NAME}"
        )
    out_dir = Path(dataset.root)
    counts = generate_dataset(synth, out_dir)
    logger.info(
        "synth: %d scenes, %d-%d bricks per scene (%d in all), seed %d, written to %s",
        len(counts), min(counts.values(), default=0), max(counts.values(), default=0),
        sum(counts.values()), synth.seed, out_dir.resolve(),
    )


if __name__ == "__main__":
    main()
