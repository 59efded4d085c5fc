"""Stage `trial`: a physics pick trial (pybullet) of each chosen mask's pick pose, or of the oracle's.

    python stages/trial.py --configuration final   # the best and topmost masks of `final`
    python stages/trial.py --oracle                # per frame the most visible, topmost object

Reads the pick stage's `pick_poses.csv` (or, for the oracle, the frames' ground truth), the
frames, the ground-truth object poses and `mesh.ply`; writes `trial.csv` and
`trial_metrics.json` (binpick/trial/evaluation.py) beside the configuration's results, or
in `results/<dataset>/oracle/`; for a configuration also the figure of `trial.figure_frames`
frames' picks before and after the lift, `reports/<dataset>/trial_lifts_<name>.png`. Data
without a mesh and object poses (captures) has no trials: the files say why. The project's synthetic scenes (the
generator's output, in either format) are rebuilt in the generator's own bin (`synth` params), other data in
the surroundings their depth shows.
"""

import json
import logging

import pandas as pd

from binpick.core.compose import configuration_parser, run_configuration_stage
from binpick.core.config import Config
from binpick.core.figures import save_figure
from binpick.core.memo import Memo
from binpick.core.paths import pick_paths, trial_figure_path, trial_paths
from binpick.data.datasets import open_dataset, spread_frame_ids
from binpick.picking.evaluation import ground_truth_geometry, read_pick_poses
from binpick.trial.evaluation import (
    TRIAL_COLUMNS,
    chosen_mask_trials,
    generator_scenes,
    lift_panels,
    oracle_trials,
    trial_summary,
)
from binpick.trial.figures import lift_figure

logger = logging.getLogger(__name__)


def main(config: Config, configuration: str | None, oracle: bool) -> None:
    dataset_name, backend = config.dataset.name, config.proposals.backend
    dataset = open_dataset(config.dataset)
    object_poses, mesh = ground_truth_geometry(dataset)
    generator = generator_scenes(config.dataset, config.synth)
    trials_csv, metrics_json = trial_paths(dataset_name, backend, configuration)
    trials_csv.parent.mkdir(parents=True, exist_ok=True)
    if mesh is None:
        skipped = (
            f"{config.dataset.root}: no mesh.ply and object poses, so no object can be simulated (a trial "
            f"needs a Siléane-format folder with both)"
        )
        logger.warning("%s: no pick trials: %s", configuration or "oracle", skipped)
        pd.DataFrame(columns=TRIAL_COLUMNS).to_csv(trials_csv, index=False)
        metrics_json.write_text(json.dumps({"skipped": skipped}, indent=1) + "\n")
        if configuration is not None:
            save_figure(lift_figure([], configuration, skipped), trial_figure_path(dataset_name, configuration))
        return
    memo = Memo()
    if oracle:
        trials = oracle_trials(
            dataset.frame_ids, dataset.load, object_poses, mesh, generator, config.pick, config.trial, memo
        )
    else:
        poses_csv = pick_paths(dataset_name, backend, configuration)[0]
        poses = read_pick_poses(poses_csv)
        if poses is None:
            raise FileNotFoundError(f"{poses_csv}: no pick poses; run the pick stage first (dvc repro)")
        trials = chosen_mask_trials(poses, dataset.load, object_poses, mesh, generator, config.trial, memo)
        frame_ids = spread_frame_ids(list(dict.fromkeys(poses["frame_id"])), config.trial.figure_frames)
        panels = lift_panels(poses, frame_ids, dataset.load, object_poses, mesh, generator, config.trial, memo)
        save_figure(lift_figure(panels, configuration), trial_figure_path(dataset_name, configuration))
    trials.to_csv(trials_csv, index=False)
    summary = trial_summary(trials)
    metrics_json.write_text(json.dumps(summary, indent=1) + "\n")
    logger.info(
        "%s: %d pick trials (%s; %s) -> %s; %s",
        configuration or "oracle",
        len(trials),
        "the generator's bin" if generator is not None else "surroundings from depth",
        memo.summary(),
        trials_csv,
        summary,
    )


if __name__ == "__main__":
    run_configuration_stage(main, configuration_parser("trial", ("--oracle", "the oracle's picks")))
