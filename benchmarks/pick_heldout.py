"""Pick poses and pick trials of `final` on held-out synthetic data (generator seeds the default
data does not use), where the pick pose's settings were chosen.

For each seed: the generator writes 30 scenes with that seed into a temporary folder; each
frame is answered by the single-frame pick (`binpick.picking.picker.Picker`, `final`), and the
chosen pick is scored as the pick and trial stages score it (contact on the matched object,
distance to the posed mesh, normal error, physics trial in the generator's bin). Prints one
row per seed, then the contact-on-object rate over the frames of all seeds together, with the
report's 95 % bootstrap interval (resampling frames). Run from the project root:

    python benchmarks/pick_heldout.py            # seeds 7 and 11
    python benchmarks/pick_heldout.py --seeds 3
"""

import argparse
import dataclasses
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np

from binpick.data.datasets import open_dataset_folder
from binpick.picking.evaluation import ground_truth_geometry, pose_errors
from binpick.picking.picker import Picker, pick_config
from binpick.report.tables import bootstrap_mean
from binpick.synth.generator import generate_dataset
from binpick.trial.episodes import matched_instance
from binpick.trial.evaluation import world_pick
from binpick.trial.suction import run_trial, trial_scene


def seed_row(seed: int, folder: Path) -> dict:
    config = pick_config("final")
    synth = dataclasses.replace(config.synth, seed=seed, out_dir=str(folder))
    generate_dataset(synth, folder)
    dataset = open_dataset_folder(folder)
    object_poses, mesh = ground_truth_geometry(dataset)
    picker = Picker(config, "final")
    errors, outcomes = [], Counter()
    for frame in dataset:
        chosen = picker(frame).chosen
        if chosen is None:
            outcomes["no_pose"] += 1
            continue
        matched = matched_instance(frame, chosen.mask)
        errors.append(pose_errors(frame, chosen.pose, matched, object_poses(frame.frame_id).get(matched), mesh))
        pick = world_pick(
            frame.camera_to_world, chosen.pose.point_m, chosen.pose.normal, chosen.pose.flatness_mm, matched
        )
        outcomes[
            run_trial(trial_scene(frame, object_poses(frame.frame_id), mesh, synth), pick, config.trial).outcome
        ] += 1

    def stat(key: str, reduce) -> float:
        return float(reduce(np.array([e[key] for e in errors], dtype=np.float64)))

    return {
        "seed": seed,
        "frames": len(dataset),
        "contact_on_object": stat("on_object", np.nanmean),
        "surface_distance_mm": stat("surface_distance_mm", np.nanmedian),
        "normal_error_deg": stat("normal_error_deg", np.nanmedian),
        "pick_success": outcomes["success"] / len(dataset),
        "outcomes": dict(outcomes),
        "on_object": [e["on_object"] for e in errors],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[7, 11])
    report = pick_config("final").report
    on_object = []
    for seed in parser.parse_args().seeds:
        with tempfile.TemporaryDirectory() as folder:
            row = seed_row(seed, Path(folder) / "heldout")
        on_object += row["on_object"]
        print(
            f"seed {row['seed']}: {row['frames']} frames, contact on object {row['contact_on_object']:.3f}, "
            f"median surface distance {row['surface_distance_mm']:.3f} mm, median normal error "
            f"{row['normal_error_deg']:.2f} deg, pick success {row['pick_success']:.3f}, outcomes {row['outcomes']}"
        )
    rate, low, high = bootstrap_mean(np.array(on_object, dtype=np.float64), report.bootstrap_resamples, report.seed)
    print(
        f"all seeds: contact on object in {int(np.nansum(on_object))} of {int(np.isfinite(on_object).sum())} frames, "
        f"{100 * rate:.1f} % [{100 * low:.1f}, {100 * high:.1f}]"
    )


if __name__ == "__main__":
    main()
