"""Stage `tune`: weights tuned on folds of scenes, and the cross-validated choices they make.

As DVC runs it (`python stages/tune.py --cross-validate`, params.yaml; by hand with Hydra
overrides after it, as the other stages take them): reads the features table of the
configured dataset and proposer, deals its scenes into `tune.folds` folds, tunes the weights
on every fold but one and chooses that fold's masks with them (binpick/scoring/tuning.py),
then tunes once more on every frame: the `tuned` configuration a user deploys. Writes
`results/<dataset>/<backend>/tuned/`: `weights.yaml` (a conf/weights file), `folds.json`
(each fold's scenes, weights and objectives), `per_frame.csv` and `metrics.json` (the
cross-validated choices, as the score stage writes them; the report's `tuned` rows).

The stage runs Optuna's TPE in-process (benchmarks/tune_speed.py times it). By hand, with
Hydra overrides as the other stages take them, or as a DVC experiment:

    python stages/tune.py --cross-validate tune.trials_per_fold=50 dataset=sileane dataset.root=/data/sileane/brick
    dvc exp run -S tune.trials_per_fold=50
"""

import json
import logging
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from binpick.core.compose import CONF_DIR, bad_input_in_one_line, configure_logging, stage_config
from binpick.core.config import Config
from binpick.core.paths import tune_paths
from binpick.scoring.scorer import WEIGHT_NAMES, choices_summary, per_frame_columns
from binpick.scoring.tuning import (
    cross_validate,
    cross_validated_per_frame,
    cross_validated_rows,
    scene_folds,
    tuning_candidates,
    tuning_objective,
    untunable_reason,
)

logger = logging.getLogger(__name__)
UNTRACKED_TUNE_KEYS = ("baseline",)  # what the stage does not read (dvc.yaml tracks the rest), so not written


def main(config: Config) -> None:
    tune, start = config.tune, time.perf_counter()
    c, scenes = tuning_candidates(config)
    paths = tune_paths(config.dataset.name, config.proposals.backend)
    paths["weights"].parent.mkdir(parents=True, exist_ok=True)
    reason = untunable_reason(c, scenes, tune)
    if reason is not None:
        write_skipped(paths, reason)
        return
    folds = scene_folds(scenes, tune.folds, tune.seed)
    tunings, everything = cross_validate(c, folds, tune)
    fold_weights = np.array([t.weights for t in tunings])
    seconds = time.perf_counter() - start
    paths["weights"].write_text(
        f"# Tuned on every frame of {config.dataset.name} ({config.proposals.backend}) by the "
        f"tune stage; reported only cross-validated (folds.json)\n"
        + yaml.safe_dump(dict(zip(WEIGHT_NAMES, everything.weights.tolist())), sort_keys=False)
    )
    cross_validated_per_frame(c, folds, fold_weights).to_csv(paths["per_frame"], index=False)
    summary = choices_summary(c, cross_validated_rows(c, folds, fold_weights))
    paths["metrics"].write_text(json.dumps(summary, indent=1) + "\n")
    folds_record = [
        {
            "fold": k,
            "scenes": sorted(set(np.array(scenes)[folds == k].tolist())),
            "weights": dict(zip(WEIGHT_NAMES, t.weights.tolist())),
            "training_objective": t.objective,
            "held_out_objective": tuning_objective(c, t.weights, folds == k, tune.pickable_share),
        }
        for k, t in enumerate(tunings)
    ]
    settings = {key: value for key, value in asdict(tune).items() if key not in UNTRACKED_TUNE_KEYS}
    paths["folds"].write_text(json.dumps({"tune": settings, "folds": folds_record}, indent=1) + "\n")
    logger.info(
        "tuned %d folds x %d trials and every frame in %.1f s: cross-validated best %s -> %s",
        tune.folds,
        tune.trials_per_fold,
        seconds,
        summary["best"],
        paths["metrics"].parent,
    )


def write_skipped(paths: dict[str, Path], reason: str) -> None:
    """The stage's outputs when the data cannot be tuned on: each says why (the report shows it)."""
    logger.warning("tune: not run: %s", reason)
    paths["weights"].write_text(f"# not tuned: {reason}\n")
    pd.DataFrame(columns=[*per_frame_columns(), "fold"]).to_csv(paths["per_frame"], index=False)
    for key in ("metrics", "folds"):
        paths[key].write_text(json.dumps({"skipped": reason}, indent=1) + "\n")


if __name__ == "__main__":
    if sys.argv[1:2] != ["--cross-validate"]:
        print("tune: error: usage: python stages/tune.py --cross-validate [Hydra overrides]", file=sys.stderr)
        raise SystemExit(2)
    configure_logging()
    with bad_input_in_one_line("tune"):
        main(stage_config(sys.argv[2:], Path(__file__).resolve().parents[1] / CONF_DIR))
