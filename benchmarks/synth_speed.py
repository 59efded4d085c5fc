"""Time `generate_dataset` for the pipeline's synth config (params.yaml, from conf/synth/default.yaml)
into a temporary folder.

Prints the total and per-scene wall time and the machine's CPU count. Run from the
project root: `python benchmarks/synth_speed.py`.
"""

import os
import tempfile
import time
from pathlib import Path

from arguments import PROJECT, benchmark_arguments  # benchmarks/arguments.py, beside this script

from binpick.core.compose import load_params
from binpick.synth.generator import generate_dataset


def main() -> None:
    benchmark_arguments(__doc__)
    synth = load_params(PROJECT / "params.yaml").synth
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        counts = generate_dataset(synth, Path(tmp) / "synthetic_bricks")
        seconds = time.perf_counter() - start
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(
        f"synth: {len(counts)} scenes ({sum(counts.values())} bricks) at {synth.width}x{synth.height} "
        f"in {seconds:.1f} s = {seconds / max(len(counts), 1):.2f} s/scene; "
        f"CPUs: {os.cpu_count()} ({usable} usable by this process)"
    )


if __name__ == "__main__":
    main()
