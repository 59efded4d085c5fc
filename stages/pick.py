"""Stage `pick`: the pick pose of each frame's chosen masks under every weight configuration,
and its errors against ground truth.

    python stages/pick.py

Reads each configuration's chosen masks (the score stage's
`results/<dataset>/<backend>/chosen/<name>.csv`: the configurations it scored), the features
table (which ground-truth object each mask matched), the cached proposals and the frames
(with, for Siléane folders, the object poses and `mesh.ply`); writes `pick_poses.csv`
(binpick/picking/evaluation.py) to `results/<dataset>/<backend>/pick/<name>/` and its summary
to `results/<dataset>/<backend>/metrics/pick/<name>.json`. A mask several configurations
chose is posed once, and a mask any run, configuration or experiment posed before on the same
frame comes from the store of results computed once (binpick/core/memo.py).
"""

import json
import logging

import pandas as pd

from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.core.memo import Memo
from binpick.core.paths import features_path, pick_paths, proposals_dir, step_dir
from binpick.data.datasets import open_dataset
from binpick.picking.evaluation import chosen_pick_poses, ground_truth_geometry, pick_summary
from binpick.proposals.cache import config_hash, load_frame_proposals
from binpick.proposals.identity import proposer_identity
from binpick.scoring.features import read_features

logger = logging.getLogger(__name__)


def main(config: Config) -> None:
    dataset_name, backend = config.dataset.name, config.proposals.backend
    chosen = {
        path.stem: pd.read_csv(path, dtype={"frame_id": str})
        for path in sorted(step_dir(dataset_name, backend, "chosen").glob("*.csv"))
    }
    table, _ = read_features(features_path(dataset_name, backend))
    matched = table.set_index(["frame_id", "mask_id"])["gt_instance_id"]
    dataset = open_dataset(config.dataset)
    proposer_hash, cache = config_hash(proposer_identity(config.proposals)), proposals_dir(dataset_name, backend)
    object_poses, mesh = ground_truth_geometry(dataset)
    memo = Memo()
    poses = chosen_pick_poses(
        chosen,
        matched,
        dataset.load,
        lambda frame: load_frame_proposals(cache, frame, proposer_hash).records,
        proposer_hash,
        object_poses,
        mesh,
        config.pick,
        memo,
    )
    for name, configuration_poses in poses.items():
        poses_csv, metrics_json = pick_paths(dataset_name, backend, name)
        poses_csv.parent.mkdir(parents=True, exist_ok=True)
        metrics_json.parent.mkdir(parents=True, exist_ok=True)
        configuration_poses.to_csv(poses_csv, index=False)
        summary = pick_summary(configuration_poses)
        metrics_json.write_text(json.dumps(summary, indent=1) + "\n")
        logger.info(
            "%s: pick poses of %d chosen masks (%s) -> %s; best mask: %s",
            name,
            len(configuration_poses),
            "with a mesh" if mesh is not None else "no mesh: no surface errors",
            poses_csv,
            summary["best"],
        )
    logger.info("results computed once: %s", memo.summary())


if __name__ == "__main__":
    run_stage(main, __file__)
