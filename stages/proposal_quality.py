"""Stage `proposal_quality`: thesis Table 1 for the configured dataset and proposal backend.

    python stages/proposal_quality.py                      # params.yaml
    python stages/proposal_quality.py proposals=sam proposals.checkpoint=...

Reads the cache of the masks stage and writes `reports/<dataset>/proposal_quality_<backend>.json`
(summary) and `..._instances.csv` (best proposal per ground-truth instance).
"""

import json
import logging

from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.core.paths import proposal_quality_paths, proposals_dir
from binpick.data.datasets import open_dataset
from binpick.proposals.identity import proposer_identity
from binpick.proposals.quality import proposal_quality_tables, summarize

logger = logging.getLogger(__name__)


def main(config: Config) -> None:
    dataset = open_dataset(config.dataset)
    backend = config.proposals.backend
    instances, frames = proposal_quality_tables(
        dataset.frame_ids,
        dataset.load,
        proposer_identity(config.proposals),
        proposals_dir(config.dataset.name, backend),
    )
    summary_path, instances_path = proposal_quality_paths(config.dataset.name, backend)
    summary_path.parent.mkdir(parents=True, exist_ok=True)
    summary = summarize(instances, frames)
    summary_path.write_text(json.dumps(summary, indent=1) + "\n")
    instances.to_csv(instances_path, index=False)
    logger.info("proposal quality of %s on %s: %s", backend, config.dataset.name, json.dumps(summary))


if __name__ == "__main__":
    run_stage(main, __file__)
