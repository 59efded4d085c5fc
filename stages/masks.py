"""Stage `masks`: mask proposals of every frame, computed once per frame and cached.

    python stages/masks.py                                  # params.yaml
    python stages/masks.py proposals=sam proposals.checkpoint=models/sam_vit_b_01ec64.pth
    python stages/masks.py dataset=sileane dataset.root=/path/to/sileane/brick
    python stages/masks.py executor=processes               # or executor=ray (conf/executor/)

Writes `data/proposals/<dataset>/<backend>/<frame>.json` (binpick/proposals/cache.py); what
the run computed, reused or found corrupt, and the proposer's seconds per computed frame,
go to `logs/masks/<dataset>/<backend>.json`, outside the DVC output, with the executor that
ran. A frame whose proposer failed gets no file: the others are done, then the stage fails
naming it (a rerun proposes only the failed frames).
"""

import json
from dataclasses import asdict

from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.core.paths import log_path, proposals_dir
from binpick.data.datasets import open_dataset
from binpick.proposals.identity import proposer_identity
from binpick.proposals.runner import make_executor, propose_dataset, raise_if_failed


def main(config: Config) -> None:
    dataset = open_dataset(config.dataset)
    backend = config.proposals.backend
    cache_dir = proposals_dir(config.dataset.name, backend)
    run = propose_dataset(
        dataset.frame_ids,
        dataset.load,
        make_executor(config.executor, config.proposals),
        proposer_identity(config.proposals),
        cache_dir,
    )
    log = log_path("masks", config.dataset.name, backend)
    log.parent.mkdir(parents=True, exist_ok=True)
    log.write_text(json.dumps({"executor": asdict(config.executor), **asdict(run)}, indent=1) + "\n")
    raise_if_failed(run, cache_dir)


if __name__ == "__main__":
    run_stage(main, __file__)
