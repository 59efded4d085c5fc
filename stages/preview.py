"""Stage `preview`: load every frame of the configured dataset, write a summary and a montage.

    python stages/preview.py dataset=sileane dataset.root=/path/to/sileane/brick
"""

import json
import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from binpick.config import DatasetConfig, PreviewConfig
from binpick.datasets import open_dataset, spread_frame_ids
from binpick.preview import dataset_summary, preview_figure

logger = logging.getLogger(__name__)


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> None:
    dataset_cfg: DatasetConfig = OmegaConf.to_object(cfg.dataset)
    preview: PreviewConfig = OmegaConf.to_object(cfg.preview)
    dataset = open_dataset(dataset_cfg)
    out_dir = Path("reports") / dataset_cfg.name
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = dataset_summary(tqdm(dataset, total=len(dataset), desc="frames", unit="frame"))
    summary["root"] = dataset_cfg.root
    (out_dir / "dataset_summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    frames = [dataset.load(frame_id) for frame_id in spread_frame_ids(dataset.frame_ids, preview.n_frames)]
    figure = preview_figure(frames, f"dataset '{dataset_cfg.name}' ({len(dataset)} frames)")
    figure.savefig(out_dir / "dataset_preview.png", dpi=80)
    logger.info("read %d frames of %s: %s; wrote %s", len(dataset), dataset_cfg.root, summary, out_dir)


if __name__ == "__main__":
    main()
