"""Stage `trial`: the pick pose of each chosen mask, then a physics pick trial (pybullet) of it; or the oracle's trials.

    python stages/trial.py            # the best and topmost masks of every configuration the score stage scored
    python stages/trial.py --oracle   # per frame the most visible, topmost object

1. Pick poses: reads each configuration's chosen masks (the score stage's
   `results/<dataset>/<backend>/chosen/<name>.csv`), the features table (which ground-truth
   object each mask matched), the cached proposals and the frames; writes `pick_poses.csv`
   (binpick/picking/evaluation.py) to `results/<dataset>/<backend>/pick/<name>/` and its
   summary to `results/<dataset>/<backend>/metrics/pick/<name>.json`. A mask several
   configurations chose is posed once.
2. Trials: a trial of each pose of `pick_poses.csv` (or, for the oracle, of the frames' ground
   truth) on the frame's scene (the ground-truth object poses and `mesh.ply`); writes
   `trial.csv` to `results/<dataset>/<backend>/trial/<name>/` and its summary to
   `results/<dataset>/<backend>/metrics/trial/<name>.json` (binpick/trial/evaluation.py), or
   both to `results/<dataset>/oracle/`; for a configuration also the figure of
   `trial.figure_frames` frames' picks before and after the lift,
   `reports/<dataset>/trial_lifts/<name>.png`.

A pose or a pick any configuration, run or experiment already computed on the same frame comes
from the store of results computed once (binpick/core/memo.py). Data without a mesh and object
poses (captures) has poses without surface errors and no trials: the files say why. The
project's synthetic scenes (the generator's output, in either format) are rebuilt in the
generator's own bin (`synth` params), other data in the surroundings their depth shows. One
stage does both steps: they read the same frames, and a stage run costs more than the poses
read back from the store.
"""

import argparse
import json
import logging
import sys
from collections.abc import Callable
from functools import cache, partial
from pathlib import Path

import pandas as pd

from binpick.core.code import code_and_libraries_sha256
from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.core.frame import Frame
from binpick.core.memo import Memo
from binpick.core.paths import features_path, pick_paths, proposals_dir, step_dir, trial_figures_dir, trial_paths
from binpick.data.datasets import open_dataset, spread_frame_ids
from binpick.data.mesh import Pose, TriangleMesh
from binpick.picking.evaluation import chosen_pick_poses, ground_truth_geometry, pick_summary, read_pick_poses
from binpick.proposals.cache import config_hash, load_frame_proposals
from binpick.proposals.identity import proposer_identity
from binpick.scoring.features import read_features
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


def write_table_and_summary(table: pd.DataFrame, summary: dict, paths: tuple[Path, Path]) -> None:
    """A table as CSV and its summary as JSON (`paths`), their folders made."""
    table_csv, metrics_json = paths
    for path in paths:
        path.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(table_csv, index=False)
    metrics_json.write_text(json.dumps(summary, indent=1) + "\n")


def draw_lift_figure(panels: list, name: str, *empty_note: str) -> bytes:
    """The PNG of the lift figure; Matplotlib is loaded only when a figure is drawn (most come
    from the store)."""
    from binpick.core.figures import figure_png
    from binpick.trial.figures import lift_figure

    return figure_png(lift_figure(panels, name, *empty_note))


def write_pick_poses(
    config: Config,
    load_frame: Callable[[str], Frame],
    object_poses: Callable[[str], dict[int, Pose]],
    mesh: TriangleMesh | None,
    memo: Memo,
) -> list[str]:
    """Step 1 (module docstring): the pick poses of every configuration's chosen masks, written;
    returns the configurations' names."""
    dataset_name, backend = config.dataset.name, config.proposals.backend
    chosen = {
        path.stem: pd.read_csv(path, dtype={"frame_id": str})
        for path in sorted(step_dir(dataset_name, backend, "chosen").glob("*.csv"))
    }
    table, _ = read_features(features_path(dataset_name, backend))
    matched = table.set_index(["frame_id", "mask_id"])["gt_instance_id"]
    proposer_hash, cache_dir = config_hash(proposer_identity(config.proposals)), proposals_dir(dataset_name, backend)
    poses = chosen_pick_poses(
        chosen,
        matched,
        load_frame,
        lambda frame: load_frame_proposals(cache_dir, frame, proposer_hash).records,
        proposer_hash,
        object_poses,
        mesh,
        config.pick,
        memo,
    )
    for name, configuration_poses in poses.items():
        poses_csv, metrics_json = pick_paths(dataset_name, backend, name)
        summary = pick_summary(configuration_poses)
        write_table_and_summary(configuration_poses, summary, (poses_csv, metrics_json))
        logger.info(
            "%s: pick poses of %d chosen masks (%s) -> %s; best mask: %s",
            name,
            len(configuration_poses),
            "with a mesh" if mesh is not None else "no mesh: no surface errors",
            poses_csv,
            summary["best"],
        )
    return list(poses)


def main(config: Config, oracle: bool) -> None:
    require_generated_with(config.synth)
    dataset_name, backend = config.dataset.name, config.proposals.backend
    dataset = open_dataset(config.dataset)
    load_frame = cache(dataset.load)  # the trials and the lift figures read the same frames
    object_poses, mesh = ground_truth_geometry(dataset)
    generator = generator_scenes(config.dataset, config.synth)
    memo = Memo()
    names = [None] if oracle else write_pick_poses(config, load_frame, object_poses, mesh, memo)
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
            write_table_and_summary(
                pd.DataFrame(columns=TRIAL_COLUMNS), {"skipped": skipped}, trial_paths(dataset_name, backend, name)
            )
            if name is not None:
                (figures / f"{name}.png").write_bytes(draw_lift_figure([], name, skipped))
        return
    if oracle:
        trials = {
            None: oracle_trials(
                dataset.frame_ids, load_frame, object_poses, mesh, generator, config.pick, config.trial, memo
            )
        }
    else:
        # read back as written, so that the trials see the values a reader of pick_poses.csv gets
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
        write_table_and_summary(configuration_trials, summary, trial_paths(dataset_name, backend, name))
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
