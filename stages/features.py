"""Stage `features`: the per-mask terms of every cached proposal, one Parquet table.

    python stages/features.py                              # params.yaml
    python stages/features.py dataset=sileane dataset.root=/path/to/sileane/brick

Reads the cache of the masks stage and writes `data/features/<dataset>/<backend>.parquet`
(columns and metadata: binpick/scoring/features.py; read it with `read_features`).
"""

import logging

from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.core.paths import features_path, proposals_dir
from binpick.data.datasets import open_dataset
from binpick.proposals.identity import proposer_identity
from binpick.scoring.features import features_table, write_features

logger = logging.getLogger(__name__)


def main(config: Config) -> None:
    dataset = open_dataset(config.dataset)
    backend = config.proposals.backend
    table, metadata = features_table(
        dataset.frame_ids,
        dataset.load,
        proposer_identity(config.proposals),
        proposals_dir(config.dataset.name, backend),
    )
    metadata["dataset"] = {"name": config.dataset.name, "root": config.dataset.root}
    out = features_path(config.dataset.name, backend)
    write_features(out, table, metadata)
    logger.info(
        "features of %s on %s: %d rows over %d frames written to %s",
        backend,
        config.dataset.name,
        len(table),
        len(metadata["frames"]),
        out,
    )


if __name__ == "__main__":
    run_stage(main, __file__)
