"""Stage `score`: score every candidate with one weight configuration, pick the best and the
topmost mask per frame, and evaluate both against ground truth.

As DVC runs it, one configuration of the pipeline (`configurations.<name>` of params.yaml),
written to `results/<dataset>/<backend>/<name>/`; with `--without-prefilter` (the stages
`score_without_prefilter`, thesis Tables 3 and 5) every proposal is a candidate, written to
`results/<dataset>/<backend>/without_prefilter/<name>/`:

    python stages/score.py --configuration final
    python stages/score.py --configuration final --without-prefilter

By hand, a Hydra app on conf/score.yaml (the pipeline's config plus `weights`), written to
Hydra's output folder (each sweep job its own, with its overrides in `.hydra/`):

    python stages/score.py weights=final
    python stages/score.py -m weights=depth_only,final filter=none,sam_confidence
    python stages/score.py weights=final weights.border=8 area=upper_limit

Reads `data/features/<dataset>/<backend>.parquet` (the features stage) and writes
`metrics.json` (metrics only), `per_frame.csv`, `chosen_masks.csv` (its frame ids and
chosen mask ids) and `ranked_candidates.csv` (the top
candidates of one frame with each weighted term).
"""

import json
import logging
import sys
from dataclasses import replace
from pathlib import Path

from omegaconf import DictConfig

from binpick.core.compose import bad_input_in_one_line, configuration_parser, run_configuration_stage, to_config
from binpick.core.config import Config, ConfigValueError, FilterConfig, WeightsConfig
from binpick.core.paths import results_dir
from binpick.scoring.features import read_proposer_features
from binpick.scoring.scorer import (
    CHOSEN_MASK_COLUMNS,
    candidates,
    per_frame_table,
    ranked_candidates,
    ranked_frame_id,
    score_summary,
    weight_vector,
)

logger = logging.getLogger(__name__)


def score(config: Config, weights_cfg: WeightsConfig, name: str, out_dir: Path) -> None:
    """Score the features table of `config`'s dataset and proposer with `weights_cfg`; write into `out_dir`."""
    weights = weight_vector(weights_cfg)
    table, metadata = read_proposer_features(config)
    cands = candidates(table, metadata["frames"], config.filter, config.area)
    frame = ranked_frame_id(config.output.ranked_frame, cands.frame_ids)
    summary = score_summary(cands, weights)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(summary, indent=1) + "\n")
    per_frame = per_frame_table(cands, weights)
    per_frame.to_csv(out_dir / "per_frame.csv", index=False)
    # The chosen masks alone: what the pick stage reads, so a weight edit that keeps the choices reruns no pick.
    per_frame[["frame_id", *CHOSEN_MASK_COLUMNS]].to_csv(out_dir / "chosen_masks.csv", index=False)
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
    DVC stage, run once per configuration, does not pay for it)."""
    import hydra
    from hydra.core.hydra_config import HydraConfig

    @hydra.main(version_base="1.3", config_path="../conf", config_name="score")
    def main(cfg: DictConfig) -> None:
        with bad_input_in_one_line("score"):
            config = to_config(cfg)
            if config.weights is None:
                raise ConfigValueError("weights: none selected: give weights=<name> (conf/weights/)")
            score(
                config,
                config.weights,
                HydraConfig.get().runtime.choices.get("weights", "weights"),
                Path(HydraConfig.get().runtime.output_dir),
            )

    main()


def pipeline_configuration(config: Config, configuration: str, without_prefilter: bool) -> None:
    """The DVC stage: `configuration` of params.yaml into its results folder; with
    `without_prefilter`, every proposal a candidate (the `filter` params are not read)."""
    if without_prefilter:
        config = replace(config, filter=FilterConfig(predicted_iou_above=None, stability_score_above=None))
    score(
        config,
        config.configurations[configuration],
        configuration,
        results_dir(config.dataset.name, config.proposals.backend, configuration, without_prefilter),
    )


if __name__ == "__main__":
    if sys.argv[1:2] == ["--configuration"]:
        stage = configuration_parser("score")
        stage.add_argument("--without-prefilter", action="store_true", help="every proposal a candidate")
        run_configuration_stage(pipeline_configuration, stage)
    else:
        hydra_app()
