"""The occlusion and separation terms and the tuned weights on data the pipeline never tuned on.

For a dataset (synthetic bricks made with another generator seed and brick count, or any
dataset folder, e.g. the real OSD captures): proposes with the pipeline's proposer, computes
the features in-process, and scores the best mask of `final`, of `final_occlusion_separation`
(the hand-set terms) and of the default data's tuned weights (`results/<dataset>/<backend>/
tuned/weights.yaml` of `dvc repro`, applied unchanged), each with 95 % bootstrap intervals over
frames, plus the paired difference to `final`. With `--grid`, the occlusion x separation grid
on top of `final` that the hand-set weights were chosen from (on seed 7). Run from the
project root after `dvc repro`:

    python benchmarks/terms_heldout.py --seed 11 --bricks 8 16
    python benchmarks/terms_heldout.py --dataset ../shared/fixtures/osd_learn
    python benchmarks/terms_heldout.py --seed 7 --grid
"""

import argparse
import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import yaml
from arguments import PROJECT  # benchmarks/arguments.py, beside this script
from tqdm import tqdm

from binpick.core.compose import load_params
from binpick.core.paths import tune_paths
from binpick.data.datasets import open_dataset_folder
from binpick.proposals.runner import build_proposer
from binpick.report.tables import bootstrap_mean
from binpick.scoring.features import frame_entry, frame_features, gt_mean_area_fraction
from binpick.scoring.scorer import WEIGHT_NAMES, best_rows, candidates, pickable, weight_vector
from binpick.synth.generator import generate_dataset

GRID = (0, 1, 2, 4, 8)  # occlusion and separation weights of --grid


def dataset_features(root: Path, config) -> tuple[pd.DataFrame, list[dict]]:
    """The features table and frame entries of every frame of the dataset folder `root`."""
    dataset = open_dataset_folder(root)
    propose = build_proposer(config.proposals)
    frames = [dataset.load(f) for f in dataset.frame_ids]
    a_gt = gt_mean_area_fraction(frames)
    tables, entries = [], []
    for frame in tqdm(frames, desc="propose and measure", unit="frame"):
        records = propose(frame)
        table, zero_area = frame_features(frame, records, a_gt)
        tables.append(table)
        entries.append(frame_entry(frame, len(records), zero_area))
    return pd.concat(tables, ignore_index=True), entries


def per_frame_choice(c, weights: np.ndarray) -> dict[str, np.ndarray]:
    """F1 and pickable (NaN where undefined) of the best mask of each evaluated frame."""
    rows = best_rows(c, weights)[c.evaluated]
    return {"f1": c.metrics["f1"][rows], "pickable_rate": pickable(c, rows)}


def print_rows(c, configurations: dict[str, np.ndarray], resamples: int, seed: int) -> None:
    reference = per_frame_choice(c, configurations["final"])
    for name, weights in configurations.items():
        chosen = per_frame_choice(c, weights)
        cells = []
        for metric, values in chosen.items():
            mean, low, high = bootstrap_mean(values, resamples, seed)
            d_mean, d_low, d_high = bootstrap_mean(values - reference[metric], resamples, seed)
            cells.append(
                "undefined"
                if math.isnan(mean)
                else f"{metric} {mean:.3f} [{low:.3f}, {high:.3f}] "
                f"(vs final {d_mean:+.3f} [{d_low:+.3f}, {d_high:+.3f}])"
            )
        print(f"  {name:28s} " + "  ".join(cells))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, help="generate 30 synthetic scenes with this generator seed")
    parser.add_argument("--bricks", type=int, nargs=2, metavar=("MIN", "MAX"), help="bricks per scene")
    parser.add_argument("--dataset", type=Path, help="a dataset folder instead of generated scenes")
    parser.add_argument("--grid", action="store_true", help="print the occlusion x separation grid on final")
    args = parser.parse_args()
    config = load_params(PROJECT / "params.yaml")
    bricks = args.bricks or (config.synth.min_bricks, config.synth.max_bricks)
    label = str(args.dataset) if args.dataset else f"seed {args.seed}, {bricks[0]}-{bricks[1]} bricks per scene"
    with tempfile.TemporaryDirectory() as folder:
        root = args.dataset
        if root is None:
            synth = dataclasses.replace(config.synth, seed=args.seed, min_bricks=bricks[0], max_bricks=bricks[1])
            root = Path(folder) / "synthetic"
            generate_dataset(synth, root)
        table, entries = dataset_features(root, config)
    c = candidates(table, entries, config.filter, config.area)
    tuned_file = PROJECT / tune_paths(config.dataset.name, config.proposals.backend)["weights"]
    tuned = yaml.safe_load(tuned_file.read_text())
    configurations = {
        name: weight_vector(config.configurations[name]) for name in ("final", "final_occlusion_separation")
    }
    configurations[f"tuned on {config.dataset.name}"] = np.array([tuned[n] for n in WEIGHT_NAMES])
    print(f"{label}: {int(c.evaluated.sum())} evaluated frames of {len(c.frame_ids)}, {len(c.mask_id)} candidates")
    print_rows(c, configurations, config.report.bootstrap_resamples, config.report.seed)
    if args.grid:
        for occlusion in GRID:
            cells = []
            for separation in GRID:
                weights = weights_of_terms(configurations["final"], occlusion, separation)
                chosen = per_frame_choice(c, weights)
                cells.append(f"{np.nanmean(chosen['f1']):.3f}/{np.nanmean(chosen['pickable_rate']):.3f}")
            print(f"  occlusion {occlusion}: " + "  ".join(f"sep {s}: {cell}" for s, cell in zip(GRID, cells)))


def weights_of_terms(final: np.ndarray, occlusion: float, separation: float) -> np.ndarray:
    weights = final.copy()
    weights[WEIGHT_NAMES.index("occlusion")], weights[WEIGHT_NAMES.index("separation")] = occlusion, separation
    return weights


if __name__ == "__main__":
    main()
