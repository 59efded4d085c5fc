"""Time of the tune stage's work: 5-fold tuning, 200 TPE trials per fold (goal <= 60 s on 2 cores),
and, for comparison, the cost per trial of the same search through Hydra's Optuna sweeper.

Reads the pipeline's features table (after `dvc repro`) and runs what `stages/tune.py
--cross-validate` runs: the fold split, one tuning per fold, the cross-validated choices, and
the tuning on every frame. Then runs `stages/tune.py -m` (the Hydra app, one job per trial) with
`--hydra-trials` trials in a temporary folder and prints its seconds per trial. Run from the
project root:

    python benchmarks/tune_speed.py [--hydra-trials 40]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from binpick.core.compose import load_params
from binpick.scoring.tuning import cross_validate, cross_validated_rows, scene_folds, tune_weights, tuning_candidates
from arguments import PROJECT  # benchmarks/arguments.py, beside this script


GOAL_S = 60.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hydra-trials", type=int, default=40)
    args = parser.parse_args()
    os.chdir(PROJECT)
    config = load_params()
    tune = config.tune
    start = time.perf_counter()
    c, scenes = tuning_candidates(config)
    folds = scene_folds(scenes, tune.folds, tune.seed)
    tunings = cross_validate(c, folds, tune)
    cross_validated_rows(c, folds, np.array([t.weights for t in tunings]))
    cv_s = time.perf_counter() - start
    tune_weights(c, np.ones(len(c.frame_ids), dtype=bool), tune)
    total_s = time.perf_counter() - start
    print(f"{len(c.frame_ids)} frames, {len(c.mask_id)} candidates, {os.cpu_count()} CPUs")
    print(f"  {tune.folds}-fold tuning, {tune.trials_per_fold} trials per fold: {cv_s:.1f} s "
          f"(goal <= {GOAL_S:g} s: {'met' if cv_s <= GOAL_S else 'missed'}); with the tuning on every frame "
          f"(the tune stage's work): {total_s:.1f} s")
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        subprocess.run([sys.executable, str(PROJECT / "stages" / "tune.py"), "-m",
                        f"hydra.sweeper.n_trials={args.hydra_trials}", f"hydra.sweep.dir={folder}"],
                       check=True, capture_output=True)
        hydra_s = time.perf_counter() - start
    print(f"  Hydra's Optuna sweeper (stages/tune.py -m), {args.hydra_trials} trials: {hydra_s:.1f} s, "
          f"{hydra_s / args.hydra_trials * 1000:.0f} ms per trial with start-up; "
          f"{tune.folds} x {tune.trials_per_fold} trials that way: about "
          f"{hydra_s / args.hydra_trials * tune.folds * tune.trials_per_fold:.0f} s")


if __name__ == "__main__":
    main()
