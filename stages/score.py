"""Stage `score`: score every candidate with one weight configuration, pick the best and the
topmost mask per frame, and evaluate both against ground truth.

    python stages/score.py weights=final
    python stages/score.py -m weights=depth_only,final filter=none,sam_confidence
    python stages/score.py weights=final weights.border=8 area=upper_limit

Reads `data/features/<dataset>/<backend>.parquet` (the features stage) and writes, into
Hydra's output folder (each sweep job its own), `metrics.json`, `per_frame.csv` and
`ranked_candidates.csv` (the top candidates of one frame with each weighted term).
"""

import json
import logging
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from binpick.config import AreaConfig, DatasetConfig, FilterConfig, ScoreOutputConfig, WeightsConfig
from binpick.errors import DatasetError
from binpick.features import read_features
from binpick.proposal_cache import config_hash
from binpick.proposals import features_path, proposer_config, proposer_identity
from binpick.scoring import WEIGHT_NAMES, candidates, per_frame_table, ranked_candidates, score_summary, weight_vector

logger = logging.getLogger(__name__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="score")
def main(cfg: DictConfig) -> None:
    dataset: DatasetConfig = OmegaConf.to_object(cfg.dataset)
    weights_cfg: WeightsConfig = OmegaConf.to_object(cfg.weights)
    filter_cfg: FilterConfig = OmegaConf.to_object(cfg.filter)
    area: AreaConfig = OmegaConf.to_object(cfg.area)
    output: ScoreOutputConfig = OmegaConf.to_object(cfg.output)
    weights = weight_vector(weights_cfg)
    proposer = proposer_config(cfg.proposals)
    path = features_path(dataset.name, proposer["backend"])
    table, metadata = read_features(path)
    expected = config_hash(proposer_identity(proposer))
    if metadata["proposer_hash"] != expected:
        raise DatasetError(path, f"made by another proposer configuration (hash {metadata['proposer_hash'][:12]}) than "
                                 f"the config says (hash {expected[:12]}); rerun the masks and features stages "
                                 f"(dvc repro) or select the proposals config the table was made with")
    cands = candidates(table, metadata["frames"], filter_cfg, area)
    choices = HydraConfig.get().runtime.choices
    summary = {
        "weights_name": choices.get("weights"), "filter": choices.get("filter"), "area_mode": area.mode,
        "dataset": dataset.name, "proposals": proposer["backend"],
        "weights": dict(zip(WEIGHT_NAMES, weights.tolist())), **score_summary(cands, weights),
    }
    frame = output.ranked_frame or cands.frame_ids[0]
    summary["ranked_frame"] = frame
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(summary, indent=1) + "\n")
    per_frame_table(cands, weights).to_csv(out_dir / "per_frame.csv", index=False)
    ranked_candidates(cands, frame, weights, output.top_k).to_csv(out_dir / "ranked_candidates.csv", index=False)
    logger.info("%s: best %s | topmost %s | %d frames evaluated, %d without candidate, %d without ground truth -> %s",
                summary["weights_name"], summary["best"], summary["topmost"], summary["frames_evaluated"],
                summary["frames_no_candidate"], summary["frames_without_ground_truth"], out_dir)


if __name__ == "__main__":
    main()
