"""End-to-end latency of the single-frame pick (`python -m binpick pick`'s work) per frame.

For every frame of a dataset folder (default: the embedded synthetic bricks, 640x480,
after `make repro`): the wall time of loading the frame, then of `Picker` (built once, as a
robot cell keeps it) on the frame without its ground truth (as a cell's frames come, so
the features step does not match masks to objects): proposals, features, score and the pick poses of the top-k
candidates (default top-k 5, the command's default), with the default proposer and
`final` weights. Every frame is picked `PASSES` times, each pass over all frames in turn, and
a frame's time per step is its median over the passes: on a shared machine one pass's times
swing by a third from run to run, so a single pass says more about the machine's neighbours
than about the frame. The worst single pass is printed too, and the first call (which pays
one-time costs: thread pools, lazily loaded code) is timed apart and not counted. Prints the
mean, median and max per step, end to end and after the proposals, against the goals
(<= 1.0 s end to end, <= 0.2 s after proposals), and the machine's CPU count. Run from the
project root:

    python benchmarks/pick_latency.py [DATASET_ROOT]
"""

import dataclasses
import os
import time

import numpy as np
from arguments import benchmark_arguments  # benchmarks/arguments.py, beside this script
from tqdm import tqdm

from binpick.data.datasets import open_dataset_folder
from binpick.picking.picker import Picker, pick_config

STEPS = ("load", "proposals", "features", "score", "pose")
GOAL_TOTAL_S, GOAL_AFTER_PROPOSALS_S = 1.0, 0.2
PASSES = 3


def main() -> None:
    root = benchmark_arguments(__doc__, dataset_root=True).root
    dataset = open_dataset_folder(root)
    picker = Picker(pick_config("final", "geometric"), "final")
    start = time.perf_counter()
    frame = dataset.load(dataset.frame_ids[0])
    picker(dataclasses.replace(frame, instances=None))
    first_call_s = time.perf_counter() - start
    timings = np.zeros((PASSES, len(dataset.frame_ids), len(STEPS)))  # seconds per pass, frame and step
    for p in range(PASSES):
        for f, frame_id in enumerate(tqdm(dataset.frame_ids, desc=f"pick, pass {p + 1} of {PASSES}", unit="frame")):
            start = time.perf_counter()
            frame = dataset.load(frame_id)
            timings[p, f, 0] = time.perf_counter() - start
            answer = picker(dataclasses.replace(frame, instances=None))
            timings[p, f, 1:] = [answer.timings_s[step] for step in STEPS[1:]]
    median = np.median(timings, axis=0)  # (frames, steps)
    table = {step: median[:, i] for i, step in enumerate(STEPS)}
    total = np.median(timings.sum(axis=2), axis=0)
    after = np.median(timings[:, :, 2:].sum(axis=2), axis=0)
    print(
        f"{len(dataset.frame_ids)} frames of {root} ({frame.shape[1]}x{frame.shape[0]}), {os.cpu_count()} CPUs; "
        f"per frame the median of {PASSES} passes"
    )
    for name, values in [*table.items(), ("end to end", total), ("after proposals", after)]:
        print(f"  {name:16s} mean {values.mean():.3f} s  median {np.median(values):.3f} s  max {values.max():.3f} s")
    print(
        f"goal end to end <= {GOAL_TOTAL_S} s: {'met' if total.max() <= GOAL_TOTAL_S else 'missed'} "
        f"(max {total.max():.3f} s); after proposals <= {GOAL_AFTER_PROPOSALS_S} s: "
        f"{'met' if after.max() <= GOAL_AFTER_PROPOSALS_S else 'missed'} (max {after.max():.3f} s)"
    )
    worst = timings.sum(axis=2).max(axis=1)
    print(
        f"worst single pass, end to end: max {worst.max():.3f} s (each pass's max: "
        f"{', '.join(f'{w:.3f}' for w in worst)}); first call, not counted: {first_call_s:.3f} s"
    )


if __name__ == "__main__":
    main()
