"""Quality and speed of the geometric proposer on a dataset (default: the embedded synthetic bricks).

For every frame: proposer wall time, number of proposals, and per ground-truth instance the
best IoU any proposal reaches (thesis Table 1). Prints the mean best IoU over instances at
least half visible, proposals per frame (min/mean/max) and seconds per frame. Run from the
project root after `dvc repro` has written the data (or give a Siléane folder):

    python benchmarks/proposals_geometric.py [DATASET_ROOT]
"""

import os
import time

import numpy as np
from arguments import PROJECT, benchmark_arguments  # benchmarks/arguments.py, beside this script
from tqdm import tqdm

from binpick.core.compose import load_params
from binpick.data.sileane import SileaneDataset
from binpick.proposals.quality import best_proposal_per_instance
from binpick.proposals.runner import build_proposer


def main() -> None:
    root = benchmark_arguments(__doc__, dataset_root=True).root
    propose = build_proposer(load_params(PROJECT / "params.yaml").proposals)  # the pipeline's proposer
    dataset = SileaneDataset(root)
    seconds, counts, best_ious = [], [], []
    for frame in tqdm(dataset, total=len(dataset), desc="frames", unit="frame"):
        start = time.perf_counter()
        records = propose(frame)
        seconds.append(time.perf_counter() - start)
        counts.append(len(records))
        best_ious += [
            b.iou
            for b in best_proposal_per_instance(records, frame.instances or (), frame.ground_truth_defined)
            if b.visible_fraction is None or b.visible_fraction >= 0.5
        ]
    print(f"{root}: {len(dataset)} frames of {frame.shape[1]}x{frame.shape[0]}, CPUs: {os.cpu_count()}")
    print(f"mean best IoU (instances >= 50 % visible, n={len(best_ious)}): {np.mean(best_ious):.3f}")
    print(f"proposals per frame: min {min(counts)}, mean {np.mean(counts):.0f}, max {max(counts)}")
    print(f"seconds per frame: mean {np.mean(seconds):.3f}, max {max(seconds):.3f}")


if __name__ == "__main__":
    main()
