"""Stage `score`: score every candidate with each weight configuration, pick the best and the
topmost mask per frame, and evaluate both against ground truth; and every result that reads
the weights beyond the dataset's frames: the bin-clearing episodes and the cell shift.

As DVC runs it (`--pipeline`), one process for every weight configuration (an edit of one
reruns this stage once, and what the store of results computed once holds for the others is
read back, binpick/core/memo.py):
1. The configurations of the pipeline (`configurations` of params.yaml) on the dataset's
   features, each written to `results/<dataset>/<backend>/score/<name>/` with its metrics in
   `results/<dataset>/<backend>/metrics/score/<name>.json`; the configurations of
   `without_prefilter` again with every proposal a candidate (thesis Tables 3 and 5), in the
   `without_prefilter/` folders of both; the chosen masks of each configuration, what the trial
   stage poses, in `results/<dataset>/<backend>/chosen/<name>.csv`; and the configurations with
   their weights, what the report reads, in `results/<dataset>/<backend>/score/configurations.json`.
2. The bin-clearing episodes of each configuration of `episodes.configurations` on the
   generator's scenes 0 .. `episodes.scenes` - 1, built live in pybullet (binpick/trial/episodes.py):
   `attempts.csv` and `episodes.csv` in `results/bin_clearing/<backend>/<name>/`, the summary in
   `results/bin_clearing/metrics/<backend>/<name>.json`. With `area.mode=gt_relative` (a sweep's
   point) no episode runs: that area term reads the dataset's ground truth when it scores, and a
   cell's frames come without; the summary then holds only `{"not_run": <why>}`, the CSVs are
   not written, and the report's bin-clearing table says so.
3. The cell shift (binpick/shift/cells.py, conf/cell_shift/default.yaml): every configuration and
   the tune stage's weights (`tuned`, tuned on the default data's frames, never on a setting) in
   cells shifted from the default data's, with the benchmark's own pre-filter and area mode
   (`cell_shift.filter`, `cell_shift.area`), so that a sweep of the pipeline's leaves them as
   they are: one row per setting, configuration and frame in
   `results/cell_shift/<backend>/frames.csv`, the means per setting and configuration in
   `results/cell_shift/metrics/<backend>.json`.
Steps 2 and 3 are independent and run at once, each in a forked process (`at_once`).

    python stages/score.py --pipeline

The episodes' and the cell shift's modules are imported where they run: they load pybullet,
which prints a line to stderr on import, and a run by hand keeps its errors in one line.

By hand, a Hydra app on conf/score.yaml (the pipeline's config plus `weights`), written to
Hydra's output folder (each sweep job its own, with its overrides in `.hydra/`):

    python stages/score.py weights=final
    python stages/score.py -m weights=depth_only,final filter=none,sam_confidence
    python stages/score.py weights=final weights.border=8 area=upper_limit

Reads `data/features/<dataset>/<backend>.parquet` (the features stage) and writes the
metrics (`metrics.json` by hand), `per_frame.csv`, `chosen_masks.csv` (its frame ids and
chosen mask ids) and `ranked_candidates.csv` (the top candidates of one frame with each
weighted term).
"""

import dataclasses
import json
import logging
import sys
from functools import partial
from pathlib import Path

import yaml
from omegaconf import DictConfig

from binpick.core.compose import bad_input_in_one_line, run_stage, to_config
from binpick.core.config import Config, ConfigValueError, FilterConfig, WeightsConfig
from binpick.core.memo import Memo
from binpick.core.paths import (
    TUNED,
    cell_shift_paths,
    chosen_masks_path,
    configurations_path,
    episode_paths,
    results_dir,
    score_metrics_path,
    tune_paths,
)
from binpick.core.processes import at_once
from binpick.picking.picker import Picker
from binpick.scoring.features import read_proposer_features
from binpick.scoring.scorer import (
    CHOSEN_MASK_COLUMNS,
    Candidates,
    candidates,
    per_frame_table,
    ranked_candidates,
    ranked_frame_id,
    score_summary,
    weight_vector,
    write_configurations,
)

logger = logging.getLogger(__name__)
NO_PREFILTER = FilterConfig(predicted_iou_above=None, stability_score_above=None)  # every proposal a candidate


def score(
    config: Config, cands: Candidates, weights_cfg: WeightsConfig, name: str, out_dir: Path, metrics: Path, chosen: Path
) -> None:
    """Score the candidates `cands` of `config`'s dataset and proposer with `weights_cfg`; write the
    tables into `out_dir`, the metrics to `metrics` and the chosen masks to `chosen`."""
    weights = weight_vector(weights_cfg)
    frame = ranked_frame_id(config.output.ranked_frame, cands.frame_ids)
    summary = score_summary(cands, weights)
    for folder in (out_dir, metrics.parent, chosen.parent):
        folder.mkdir(parents=True, exist_ok=True)
    metrics.write_text(json.dumps(summary, indent=1) + "\n")
    per_frame = per_frame_table(cands, weights)
    per_frame.to_csv(out_dir / "per_frame.csv", index=False)
    per_frame[["frame_id", *CHOSEN_MASK_COLUMNS]].to_csv(chosen, index=False)
    ranked_candidates(cands, frame, weights, config.output.top_k).to_csv(out_dir / "ranked_candidates.csv", index=False)
    logger.info(
        "%s: best %s | topmost %s | %d frames evaluated, %d without candidate, %d without ground truth -> %s",
        name,
        summary["best"],
        summary["topmost"],
        summary["frames_evaluated"],
        summary["frames_no_candidate"],
        summary["frames_without_ground_truth"],
        out_dir,
    )


def hydra_app() -> None:
    """A run by hand: the Hydra app on conf/score.yaml (Hydra is imported only here, so the
    DVC stage does not pay for it)."""
    import hydra
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    @hydra.main(version_base="1.3", config_path="../conf", config_name="score")
    def main(cfg: DictConfig) -> None:
        with bad_input_in_one_line("score", keep_going=HydraConfig.get().mode == RunMode.MULTIRUN):
            config = to_config(cfg)
            if config.weights is None:
                raise ConfigValueError("weights: none selected: give weights=<name> (conf/weights/)")
            table, metadata = read_proposer_features(config)
            out_dir = Path(HydraConfig.get().runtime.output_dir)
            name = HydraConfig.get().runtime.choices.get("weights", "weights")
            cands = candidates(table, metadata["frames"], config.filter, config.area)
            score(config, cands, config.weights, name, out_dir, out_dir / "metrics.json", out_dir / "chosen_masks.csv")

    main()


NOT_RUN = (
    "area.mode=gt_relative reads the ground truth when it scores, and a cell's frames come without it "
    "(the pick command refuses it too)"
)


def bin_clearing(config: Config) -> None:
    """The bin-clearing episodes of every configuration of `episodes.configurations` (module docstring, 2)."""
    from binpick.trial.episodes import episode_summary, run_episodes  # pybullet: see the module docstring

    memo = Memo()
    for name in config.episodes.configurations:
        attempts_csv, episodes_csv, metrics_json = episode_paths(config.proposals.backend, name)
        for path in (attempts_csv, metrics_json):
            path.parent.mkdir(parents=True, exist_ok=True)
        if config.area.mode == "gt_relative":
            metrics_json.write_text(json.dumps({"not_run": NOT_RUN}, indent=1) + "\n")
            logger.warning("%s: no bin-clearing episodes: %s -> %s", name, NOT_RUN, metrics_json)
            continue
        picker = Picker(dataclasses.replace(config, weights=config.configurations[name]), name)
        attempts, episodes = run_episodes(config.synth, picker, config.episodes, config.trial, memo)
        attempts.to_csv(attempts_csv, index=False)
        episodes.to_csv(episodes_csv, index=False)
        summary = episode_summary(attempts, episodes)[name]
        metrics_json.write_text(json.dumps(summary, indent=1) + "\n")
        logger.info(
            "%s: %d bin-clearing episodes, %d of %d objects cleared in %d attempts -> %s",
            name,
            summary["episodes"],
            summary["cleared"],
            summary["objects"],
            summary["attempts"],
            episodes_csv,
        )
    logger.info("bin clearing, results computed once: %s", memo.summary())


def cell_shift(config: Config) -> None:
    """Every configuration and the tuned weights in the shifted cells (module docstring, 3)."""
    from binpick.shift.cells import cell_shift_results, cell_shift_summary  # pybullet: see the module docstring

    memo = Memo()
    first = next(iter(config.configurations))
    shift = config.cell_shift  # its own pre-filter and area mode (conf/cell_shift/default.yaml)
    analysed = dataclasses.replace(config, weights=config.configurations[first], filter=shift.filter, area=shift.area)
    weights = {name: weight_vector(w) for name, w in config.configurations.items()}
    tuned = yaml.safe_load(tune_paths(config.dataset.name, config.proposals.backend)["weights"].read_text())
    if isinstance(tuned, dict):  # else the tune stage wrote why it did not tune
        weights[TUNED] = weight_vector(WeightsConfig(**tuned))
    frames = cell_shift_results(config.synth, shift, Picker(analysed, first), weights, config.trial, memo)
    frames_csv, metrics_json = cell_shift_paths(config.proposals.backend)
    for path in (frames_csv, metrics_json):
        path.parent.mkdir(parents=True, exist_ok=True)
    frames.to_csv(frames_csv, index=False)
    metrics_json.write_text(json.dumps(cell_shift_summary(frames), indent=1) + "\n")
    logger.info(
        "%d settings x %d configurations x %d scenes -> %s", len(shift.settings), len(weights), shift.scenes, frames_csv
    )
    logger.info("cell shift, results computed once: %s", memo.summary())


def pipeline(config: Config) -> None:
    """The DVC stage (module docstring): the features are read once, the candidates built once
    per pre-filter setting; then the episodes and the cell shift, at once (`at_once`: each
    writes its own files)."""
    table, metadata = read_proposer_features(config)
    dataset, backend = config.dataset.name, config.proposals.backend
    write_configurations(configurations_path(dataset, backend), config.configurations)
    for without_prefilter, names in ((False, list(config.configurations)), (True, config.without_prefilter)):
        cands = candidates(table, metadata["frames"], NO_PREFILTER if without_prefilter else config.filter, config.area)
        for name in names:
            out_dir = results_dir(dataset, backend, name, without_prefilter)
            metrics = score_metrics_path(dataset, backend, name, without_prefilter)
            chosen = (
                out_dir / "chosen_masks.csv" if without_prefilter else chosen_masks_path(dataset, backend, name)
            )  # the trial stage's input: only the configurations' own
            score(config, cands, config.configurations[name], name, out_dir, metrics, chosen)
    from binpick.synth.generator import require_generated_with  # pybullet: see the module docstring

    require_generated_with(config.synth)
    at_once([partial(bin_clearing, config), partial(cell_shift, config)])  # independent


if __name__ == "__main__":
    if sys.argv[1:] == ["--pipeline"]:
        sys.argv[1:] = []
        run_stage(pipeline, __file__)
    else:
        hydra_app()
