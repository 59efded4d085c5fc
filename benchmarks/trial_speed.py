"""Speed of the physics pick trial (binpick/trial/suction.py) per frame and per pick.

For every frame of the default data (after `make repro`): the best and the topmost mask of
`final` are tried, each in its freshly built and settled trial scene (the trial stage's work,
from `pick_poses.csv`, on an empty store of results computed once). Prints the mean and max
wall seconds per frame and per pick against the goal (<= 2 s per pick on 2 cores), and the
machine's CPU count. Run from the project root:

    python benchmarks/trial_speed.py
"""

import os
import tempfile
import time

import numpy as np
import pandas as pd
from arguments import benchmark_arguments  # benchmarks/arguments.py, beside this script

from binpick.core.code import code_sha256
from binpick.core.compose import load_params
from binpick.core.memo import Memo
from binpick.core.paths import pick_paths
from binpick.data.datasets import open_dataset
from binpick.picking.evaluation import ground_truth_geometry
from binpick.trial.evaluation import TRIAL_CODE, frame_trials, pose_picks
from binpick.trial.suction import trial_scene

GOAL_PER_PICK_S = 2.0


def main() -> None:
    benchmark_arguments(__doc__)
    config = load_params()
    dataset = open_dataset(config.dataset)
    object_poses, mesh = ground_truth_geometry(dataset)
    poses = pd.read_csv(
        pick_paths(config.dataset.name, config.proposals.backend, "final")[0],
        dtype={"frame_id": str, "no_pose_reason": object},
    )
    seconds, picks = [], 0
    memo = Memo(tempfile.mkdtemp())  # an empty store: every trial is simulated
    code = code_sha256(TRIAL_CODE)
    for frame_id, rows in poses.groupby("frame_id", sort=False):
        frame = dataset.load(frame_id)
        frame_picks = pose_picks(frame, rows)
        start = time.perf_counter()
        scene = trial_scene(frame, object_poses(frame_id), mesh, config.synth)
        frame_trials(frame, frame_picks, scene, config.trial, memo, code)
        seconds.append(time.perf_counter() - start)
        picks += sum(pick is not None for *_, pick in frame_picks)
    per_frame = np.array(seconds)
    per_pick = per_frame.sum() / max(picks, 1)
    print(
        f"{len(per_frame)} frames, {picks} picks, {os.cpu_count()} CPUs: per frame (its picks, each "
        f"with its scene and settling) mean "
        f"{per_frame.mean():.3f} s, max {per_frame.max():.3f} s; per pick {per_pick:.3f} s "
        f"(goal <= {GOAL_PER_PICK_S} s: {'met' if per_pick <= GOAL_PER_PICK_S else 'missed'})"
    )


if __name__ == "__main__":
    main()
