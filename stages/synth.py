"""Stage `synth`: write the synthetic bricks dataset (`synth.format`: Siléane or BOP) to `synth.out_dir`.

    python stages/synth.py                     # as DVC runs it: params.yaml
    python stages/synth.py synth.n_scenes=5    # by hand: conf/ with Hydra overrides

It replaces the content of that folder (a folder holding anything else is refused).
`dataset=synthetic_bricks` reads the same folder; the stage does not depend on which
dataset the pipeline runs on.
"""

import logging
from pathlib import Path

from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.synth.generator import generate_dataset

logger = logging.getLogger(__name__)


def main(config: Config) -> None:
    out_dir = Path(config.synth.out_dir)
    counts = generate_dataset(config.synth, out_dir)
    logger.info(
        "synth: %d scenes, %d-%d bricks per scene (%d in all), seed %d, written to %s",
        len(counts),
        min(counts.values(), default=0),
        max(counts.values(), default=0),
        sum(counts.values()),
        config.synth.seed,
        out_dir.resolve(),
    )


if __name__ == "__main__":
    run_stage(main, __file__)
