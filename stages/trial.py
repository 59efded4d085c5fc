"""Stage `trial`: a physics pick trial (pybullet) of each chosen mask's pick pose, or of the oracle's.

    python stages/trial.py            # the best and topmost masks of every configuration the pick stage posed
    python stages/trial.py --oracle   # per frame the most visible, topmost object

Reads the pick stage's `pick_poses.csv` of each configuration (or, for the oracle, the
frames' ground truth), the frames, the ground-truth object poses and `mesh.ply`; writes
`trial.csv` to `results/<dataset>/<backend>/trial/<name>/` and its summary to
`results/<dataset>/<backend>/metrics/trial/<name>.json` (binpick/trial/evaluation.py), or
both to `results/<dataset>/oracle/`; for a configuration also the figure of
`trial.figure_frames` frames' picks before and after the lift,
`reports/<dataset>/trial_lifts/<name>.png`. A pick any configuration, run or experiment
already tried on the same scene comes from the store of results computed once
(binpick/core/memo.py). Data without a mesh and object poses (captures) has no trials: the
files say why. The project's synthetic scenes (the generator's output, in either format) are
rebuilt in the generator's own bin (`synth` params), other data in the surroundings their
depth shows.
"""

import argparse
import json
import logging
import sys
from functools import cache, partial
from pathlib import Path

import pandas as pd

from binpick.core.code import code_and_libraries_sha256
from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.core.memo import Memo
from binpick.core.paths import pick_paths, step_dir, trial_figures_dir, trial_paths
from binpick.data.datasets import open_dataset, spread_frame_ids
from binpick.picking.evaluation import ground_truth_geometry, read_pick_poses
from binpick.synth.generator import require_generated_with
from binpick.trial.evaluation import (
    TRIAL_COLUMNS,
    chosen_mask_trials,
    generator_scenes,
    lift_panels,
    oracle_trials,
    trial_summary,
)

logger = logging.getLogger(__name__)
LIFT_FIGURE_CODE = "binpick/trial/figures.py"  # its import closure draws the lift figure


def write_trials(trials: pd.DataFrame, summary: dict, paths: tuple[Path, Path]) -> None:
    trials_csv, metrics_json = paths
    for path in paths:
        path.parent.mkdir(parents=True, exist_ok=True)
    trials.to_csv(trials_csv, index=False)
    metrics_json.write_text(json.dumps(summary, indent=1) + "\n")


def draw_lift_figure(panels: list, name: str, *empty_note: str) -> bytes:
    """The PNG of the lift figure; Matplotlib is loaded only when a figure is drawn (most come
    from the store)."""
    from binpick.core.figures import figure_png
    from binpick.trial.figures import lift_figure

    return figure_png(lift_figure(panels, name, *empty_note))


def main(config: Config, oracle: bool) -> None:
    require_generated_with(config.synth)
    dataset_name, backend = config.dataset.name, config.proposals.backend
    dataset = open_dataset(config.dataset)
    load_frame = cache(dataset.load)  # the trials and the lift figures read the same frames
    object_poses, mesh = ground_truth_geometry(dataset)
    generator = generator_scenes(config.dataset, config.synth)
    posed = sorted(p.parent.name for p in step_dir(dataset_name, backend, "pick").glob("*/pick_poses.csv"))
    names = [None] if oracle else posed
    figures = trial_figures_dir(dataset_name)
    if not oracle:
        figures.mkdir(parents=True, exist_ok=True)
    if mesh is None:
        skipped = (
            f"{config.dataset.root}: no mesh.ply and object poses, so no object can be simulated (a trial "
            f"needs a Siléane-format folder with both)"
        )
        logger.warning("no pick trials: %s", skipped)
        for name in names:
            write_trials(
                pd.DataFrame(columns=TRIAL_COLUMNS), {"skipped": skipped}, trial_paths(dataset_name, backend, name)
            )
            if name is not None:
                (figures / f"{name}.png").write_bytes(draw_lift_figure([], name, skipped))
        return
    memo = Memo()
    if oracle:
        trials = {
            None: oracle_trials(
                dataset.frame_ids, load_frame, object_poses, mesh, generator, config.pick, config.trial, memo
            )
        }
    else:
        poses = {name: read_pick_poses(pick_paths(dataset_name, backend, name)[0]) for name in names}
        trials = chosen_mask_trials(poses, load_frame, object_poses, mesh, generator, config.trial, memo)
        figure_code = code_and_libraries_sha256(LIFT_FIGURE_CODE)
        for name, configuration_poses in poses.items():
            frame_ids = spread_frame_ids(
                list(dict.fromkeys(configuration_poses["frame_id"])), config.trial.figure_frames
            )
            panels = lift_panels(
                configuration_poses, frame_ids, load_frame, object_poses, mesh, generator, config.trial, memo
            )
            key = {"panels": panels, "configuration": name, "code": figure_code}
            png = memo.get("lift_figure", key, partial(draw_lift_figure, panels, name))
            (figures / f"{name}.png").write_bytes(png)
    for name, configuration_trials in trials.items():
        summary = trial_summary(configuration_trials)
        write_trials(configuration_trials, summary, trial_paths(dataset_name, backend, name))
        logger.info(
            "%s: %d pick trials (%s) -> %s; %s",
            name or "oracle",
            len(configuration_trials),
            "the generator's bin" if generator is not None else "surroundings from depth",
            trial_paths(dataset_name, backend, name)[0],
            summary,
        )
    logger.info("results computed once: %s", memo.summary())


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="trial", description="The trial stage as DVC runs it (see dvc.yaml).")
    parser.add_argument("--oracle", action="store_true", help="the oracle's picks")
    arguments, sys.argv[1:] = parser.parse_known_args()  # the rest: Hydra overrides of a run by hand
    run_stage(lambda config: main(config, arguments.oracle), __file__)
