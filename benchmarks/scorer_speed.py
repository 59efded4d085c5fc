"""Speed of the scoring stage on the default features table (run `dvc repro` first).

1. The in-process scorer: weight vectors evaluated per second (score every candidate,
   argmin per frame, metric lookup) on the 30-frame table, with the thesis's pre-filter.
2. `python stages/score.py -m weights=<the six configurations>`: wall time of the sweep.

    python benchmarks/scorer_speed.py
"""

import os
import subprocess
import sys
import time

import numpy as np
from arguments import PROJECT, benchmark_arguments  # benchmarks/arguments.py, beside this script

from binpick.core.compose import load_params
from binpick.core.paths import features_path
from binpick.scoring.features import read_features
from binpick.scoring.scorer import WEIGHT_NAMES, candidates, many_weights_f1

N_VECTORS = 100_000


def main() -> None:
    benchmark_arguments(__doc__)
    config = load_params(PROJECT / "params.yaml")
    table, metadata = read_features(PROJECT / features_path(config.dataset.name, config.proposals.backend))
    c = candidates(table, metadata["frames"], config.filter, config.area)
    weights = np.random.default_rng(0).uniform(0, 30, (N_VECTORS, len(WEIGHT_NAMES)))
    start = time.perf_counter()
    f1 = many_weights_f1(c, weights)
    seconds = time.perf_counter() - start
    print(
        f"scorer: {N_VECTORS} weight vectors on {len(c.frame_ids)} frames, {len(c.mask_id)} candidates "
        f"in {seconds:.2f} s = {N_VECTORS / seconds:,.0f} vectors/s (best mean F1 {np.nanmax(f1):.3f}); "
        f"CPUs: {os.cpu_count()}"
    )
    options = sorted(p.stem for p in (PROJECT / "conf" / "weights").glob("*.yaml"))
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "stages/score.py", "-m", f"weights={','.join(options)}", "hydra.sweep.dir=multirun/benchmark"],
        cwd=PROJECT,
        check=True,
        capture_output=True,
    )
    print(f"score.py -m over {len(options)} configurations: {time.perf_counter() - start:.1f} s wall")


if __name__ == "__main__":
    main()
