"""Stage `score`: score every candidate with each weight configuration, pick the best and the
topmost mask per frame, and evaluate both against ground truth.

As DVC runs it (`--pipeline`), every configuration of the pipeline (`configurations` of
params.yaml), each written to `results/<dataset>/<backend>/score/<name>/` with its metrics in
`results/<dataset>/<backend>/metrics/score/<name>.json`; and the configurations of
`without_prefilter` again with every proposal a candidate (thesis Tables 3 and 5), in the
`without_prefilter/` folders of both; the chosen masks of each configuration, what the pick
stage reads, in `results/<dataset>/<backend>/chosen/<name>.csv`; and the configurations with
their weights, what the report and the cell-shift stage read, in
`results/<dataset>/<backend>/score/configurations.json`:

    python stages/score.py --pipeline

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

import json
import logging
import sys
from pathlib import Path

from omegaconf import DictConfig

from binpick.core.compose import bad_input_in_one_line, run_stage, to_config
from binpick.core.config import Config, ConfigValueError, FilterConfig, WeightsConfig
from binpick.core.paths import chosen_masks_path, configurations_path, results_dir, score_metrics_path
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


def pipeline(config: Config) -> None:
    """The DVC stage (module docstring): the features are read once, the candidates built once
    per pre-filter setting."""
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
            )  # the pick stage's input: only the configurations' own
            score(config, cands, config.configurations[name], name, out_dir, metrics, chosen)


if __name__ == "__main__":
    if sys.argv[1:] == ["--pipeline"]:
        sys.argv[1:] = []
        run_stage(pipeline, __file__)
    else:
        hydra_app()
