"""Stage `proposal_quality`: thesis Table 1 for the configured dataset and proposal backend.

    python stages/proposal_quality.py                      # default data, geometric proposer
    python stages/proposal_quality.py proposals=sam proposals.checkpoint=...

Reads the cache of the masks stage and writes `reports/<dataset>/proposal_quality_<backend>.json`
(summary) and `..._instances.csv` (best proposal per ground-truth instance).
"""

import json
import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from binpick.config import DatasetConfig
from binpick.datasets import open_dataset
from binpick.proposal_quality import proposal_quality_tables, summarize
from binpick.proposals import proposals_dir, proposer_config, proposer_identity

logger = logging.getLogger(__name__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> None:
    dataset_cfg: DatasetConfig = OmegaConf.to_object(cfg.dataset)
    dataset = open_dataset(dataset_cfg)
    config = proposer_config(cfg.proposals)
    backend = config["backend"]
    instances, frames = proposal_quality_tables(dataset.frame_ids, dataset.load, proposer_identity(config),
                                                proposals_dir(dataset_cfg.name, backend))
    out_dir = Path("reports") / dataset_cfg.name
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(instances, frames)
    (out_dir / f"proposal_quality_{backend}.json").write_text(json.dumps(summary, indent=1) + "\n")
    instances.to_csv(out_dir / f"proposal_quality_{backend}_instances.csv", index=False)
    logger.info("proposal quality of %s on %s: %s", backend, dataset_cfg.name, json.dumps(summary))


if __name__ == "__main__":
    main()
