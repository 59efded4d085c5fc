"""Stage `preview`: load every frame of the configured dataset, write a summary and a montage.

python stages/preview.py                                                  # params.yaml
python stages/preview.py dataset=sileane dataset.root=/path/to/sileane/brick
"""

import json
import logging

from tqdm import tqdm

from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.core.paths import reports_dir
from binpick.data.datasets import open_dataset, spread_frame_ids
from binpick.report.preview import dataset_summary, preview_figure

logger = logging.getLogger(__name__)


def main(config: Config) -> None:
    dataset = open_dataset(config.dataset)
    out_dir = reports_dir(config.dataset.name)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = dataset_summary(tqdm(dataset, total=len(dataset), desc="frames", unit="frame"))
    summary["root"] = config.dataset.root
    frames = [dataset.load(frame_id) for frame_id in spread_frame_ids(dataset.frame_ids, config.preview.n_frames)]
    figure = preview_figure(frames, f"dataset '{config.dataset.name}' ({len(dataset)} frames)")
    figure.savefig(out_dir / "dataset_preview.png", dpi=80)
    (out_dir / "dataset_summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    logger.info("read %d frames of %s: %s; wrote %s", len(dataset), config.dataset.root, summary, out_dir)


if __name__ == "__main__":
    run_stage(main, __file__)
