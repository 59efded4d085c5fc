"""Stage `synth`: write the synthetic bricks dataset (Siléane format) to `dataset.root`.

    python stages/synth.py                     # as DVC runs it: params.yaml
    python stages/synth.py synth.n_scenes=5    # by hand: conf/ with Hydra overrides

Only `dataset=synthetic_bricks` is accepted: the stage replaces the content of the dataset folder.
"""

import logging
from pathlib import Path

from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.synth.generator import generate_dataset

logger = logging.getLogger(__name__)

DATASET_NAME = "synthetic_bricks"


def main(config: Config) -> None:
    if config.dataset.name != DATASET_NAME:
        raise ValueError(f"the synth stage writes the '{DATASET_NAME}' dataset, but dataset={config.dataset.name} "
                         f"is selected; run it with dataset={DATASET_NAME}")
    out_dir = Path(config.dataset.root)
    counts = generate_dataset(config.synth, out_dir)
    logger.info("synth: %d scenes, %d-%d bricks per scene (%d in all), seed %d, written to %s",
                len(counts), min(counts.values(), default=0), max(counts.values(), default=0),
                sum(counts.values()), config.synth.seed, out_dir.resolve())


if __name__ == "__main__":
    run_stage(main, __file__)
