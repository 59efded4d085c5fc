"""Speed of `binpick.scoring.features.frame_features` at the thesis's scale: 400 proposals per frame.

For every frame of a Siléane dataset (default: the embedded synthetic bricks, 640x480): the
geometric proposer's masks, padded with random boxes and discs (or cut) to exactly 400
records, then the wall time of `frame_features` on them (RLE decoding, depth medians,
inpainting where needed, contours, ground-truth IoUs). Prints mean and max seconds per
frame and the machine's CPU count. Run from the project root:

    python benchmarks/features_speed.py [DATASET_ROOT]
"""

import os
import time

import numpy as np
from arguments import PROJECT, benchmark_arguments  # benchmarks/arguments.py, beside this script
from tqdm import tqdm

from binpick.core.compose import load_params
from binpick.core.frame import Frame
from binpick.data.sileane import SileaneDataset
from binpick.proposals.records import MaskRecord, make_record
from binpick.proposals.runner import build_proposer
from binpick.scoring.features import frame_features, gt_mean_area_fraction

PROPOSALS_PER_FRAME = 400


def random_mask(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A random box or disc of 0.1 %-10 % of the image, (H, W) bool."""
    h, w = shape
    side = int(np.sqrt(rng.uniform(0.001, 0.1) * h * w))
    y, x = int(rng.integers(0, h - side)), int(rng.integers(0, w - side))
    if rng.random() < 0.5:
        mask = np.zeros(shape, bool)
        mask[y : y + side, x : x + side] = True
        return mask
    yy, xx = np.ogrid[:h, :w]
    return (yy - y - side / 2) ** 2 + (xx - x - side / 2) ** 2 <= (side / 2) ** 2


def padded_proposals(frame: Frame, records: list[MaskRecord], rng: np.random.Generator) -> list[MaskRecord]:
    """`records` cut or padded with random masks to exactly PROPOSALS_PER_FRAME."""
    h, w = frame.shape
    extra = [
        make_record(random_mask(frame.shape, rng), rng.random(), rng.random(), [[0, 0]], [0, 0, w, h], "geometric")
        for _ in range(PROPOSALS_PER_FRAME - len(records))
    ]
    return (records + extra)[:PROPOSALS_PER_FRAME]


def main() -> None:
    root = benchmark_arguments(__doc__, dataset_root=True).root
    propose = build_proposer(load_params(PROJECT / "params.yaml").proposals)  # the pipeline's proposer
    dataset = SileaneDataset(root)
    a_gt = gt_mean_area_fraction(dataset)
    rng = np.random.default_rng(0)
    seconds, geometric_counts = [], []
    for frame in tqdm(dataset, total=len(dataset), desc="frames", unit="frame"):
        records = propose(frame)
        geometric_counts.append(len(records))
        records = padded_proposals(frame, records, rng)
        start = time.perf_counter()
        frame_features(frame, records, a_gt)
        seconds.append(time.perf_counter() - start)
    print(f"{root}: {len(dataset)} frames of {frame.shape[1]}x{frame.shape[0]}, CPUs: {os.cpu_count()}")
    print(
        f"geometric proposals per frame: mean {np.mean(geometric_counts):.0f} (padded or cut to {PROPOSALS_PER_FRAME})"
    )
    print(f"frame_features seconds per frame: mean {np.mean(seconds):.3f}, max {max(seconds):.3f}")


if __name__ == "__main__":
    main()
