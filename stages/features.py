"""Stage `features`: the per-mask terms of every cached proposal, one Parquet table.

    python stages/features.py                              # default data, geometric proposer
    python stages/features.py dataset=sileane dataset.root=/path/to/sileane/brick

Reads the cache of the masks stage and writes `data/features/<dataset>/<backend>.parquet`
(columns and metadata: binpick/features.py; read it with `binpick.features.read_features`).
"""

import logging

import hydra
from omegaconf import DictConfig, OmegaConf

from binpick.config import DatasetConfig
from binpick.datasets import open_dataset
from binpick.features import features_table, write_features
from binpick.proposals import features_path, proposals_dir, proposer_config, proposer_identity

logger = logging.getLogger(__name__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> None:
    dataset_cfg: DatasetConfig = OmegaConf.to_object(cfg.dataset)
    dataset = open_dataset(dataset_cfg)
    config = proposer_config(cfg.proposals)
    backend = config["backend"]
    table, metadata = features_table(dataset.frame_ids, dataset.load, proposer_identity(config),
                                     proposals_dir(dataset_cfg.name, backend))
    metadata["dataset"] = {"name": dataset_cfg.name, "root": dataset_cfg.root}
    out = features_path(dataset_cfg.name, backend)
    write_features(out, table, metadata)
    logger.info("features of %s on %s: %d rows over %d frames written to %s",
                backend, dataset_cfg.name, len(table), len(metadata["frames"]), out)


if __name__ == "__main__":
    main()
