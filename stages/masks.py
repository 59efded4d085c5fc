"""Stage `masks`: mask proposals of every frame, computed once per frame and cached.

    python stages/masks.py                                   # geometric proposer, default data
    python stages/masks.py proposals=sam proposals.checkpoint=/path/sam_vit_b_01ec64.pth
    python stages/masks.py dataset=sileane dataset.root=/path/to/sileane/brick

Writes `data/proposals/<dataset>/<backend>/<frame>.json` (see binpick/proposal_cache.py)
and `.../run.json`, what this run computed, reused or found corrupt.
"""

import json
import logging
from dataclasses import asdict

import hydra
from omegaconf import DictConfig, OmegaConf

from binpick.config import DatasetConfig
from binpick.datasets import open_dataset
from binpick.proposals import build_proposer, propose_dataset, proposals_dir, proposer_identity

logger = logging.getLogger(__name__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> None:
    dataset_cfg: DatasetConfig = OmegaConf.to_object(cfg.dataset)
    dataset = open_dataset(dataset_cfg)
    propose, proposer_config = build_proposer(cfg.proposals)
    out_dir = proposals_dir(dataset_cfg.name, proposer_config["backend"])
    run = propose_dataset(dataset.frame_ids, dataset.load, propose, proposer_identity(proposer_config), out_dir)
    (out_dir.parent / f"{proposer_config['backend']}_run.json").write_text(json.dumps(asdict(run), indent=1) + "\n")


if __name__ == "__main__":
    main()
