"""Time of the tune stage's work: 5-fold tuning, 200 TPE trials per fold (goal <= 60 s on 2 cores).

Reads the pipeline's features table (after `dvc repro`) and runs what `stages/tune.py
--cross-validate` runs: the fold split, one tuning per fold and the tuning on every frame, in
processes of their own (`binpick.scoring.tuning.tune_many`), and the cross-validated choices;
then the same tunings one after another in this process, for the ratio. Run from the project root:

    python benchmarks/tune_speed.py
"""

import os
import time

import numpy as np
from arguments import PROJECT, benchmark_arguments  # benchmarks/arguments.py, beside this script

from binpick.core.compose import load_params
from binpick.scoring.tuning import cross_validate, cross_validated_rows, scene_folds, tune_weights, tuning_candidates

GOAL_S = 60.0


def main() -> None:
    benchmark_arguments(__doc__)
    os.chdir(PROJECT)
    config = load_params()
    tune = config.tune
    start = time.perf_counter()
    c, scenes = tuning_candidates(config)
    folds = scene_folds(scenes, tune.folds, tune.seed)
    tunings, _ = cross_validate(c, folds, tune)
    cross_validated_rows(c, folds, np.array([t.weights for t in tunings]))
    stage_s = time.perf_counter() - start
    start = time.perf_counter()
    for k in range(tune.folds):
        tune_weights(c, folds != k, tune)
    tune_weights(c, np.ones(len(c.frame_ids), dtype=bool), tune)
    serial_s = time.perf_counter() - start
    print(f"{len(c.frame_ids)} frames, {len(c.mask_id)} candidates, {os.cpu_count()} CPUs")
    print(
        f"  {tune.folds}-fold tuning, {tune.trials_per_fold} trials per fold, and the tuning on every frame "
        f"(the tune stage's work): {stage_s:.1f} s (goal <= {GOAL_S:g} s: {'met' if stage_s <= GOAL_S else 'missed'}); "
        f"the same tunings one after another: {serial_s:.1f} s ({serial_s / stage_s:.2f} x)"
    )


if __name__ == "__main__":
    main()
