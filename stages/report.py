"""Stage `report`: the thesis's tables and figures for the configured dataset, in `reports/<dataset>/`.

    python stages/report.py
    python stages/report.py dataset=sileane dataset.root=/path/to/sileane/brick

Reads the score stages' results (`results/<dataset>/<backend>/<configuration>/`), the
proposal-quality tables and the cached proposals; writes Table 11 and Table 1 (Markdown,
CSV, LaTeX, 95 % bootstrap intervals), the per-frame table, the figures and `README.md`,
which shows it all. A configuration whose results are missing is marked, the rest renders.
"""

import json
import logging
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.core.evaluation import METRICS
from binpick.core.paths import proposal_quality_paths, proposals_dir, reports_dir, results_dir
from binpick.data.datasets import open_dataset
from binpick.proposals.cache import config_hash
from binpick.proposals.quality import MIN_VISIBLE_FRACTION
from binpick.proposals.runner import proposer_identity
from binpick.report.figures import (
    border_distance_figure,
    border_distance_summary,
    metrics_figure,
    overlay_montage,
    percent_text,
    ranked_candidates_figure,
)
from binpick.report.tables import (
    CONFIDENCE,
    TABLE11_COUNTS,
    display_table,
    overlay_panels,
    read_configuration,
    report_page,
    table1,
    table11,
    write_table,
)
from binpick.scoring.scorer import SUMMARY_METRICS, ranked_frame_id

logger = logging.getLogger(__name__)


def save(figure: plt.Figure, path: Path, dpi: int = 110) -> None:
    """Write a figure as PNG; fast zlib compression (level 1): a weight edit redraws every figure."""
    figure.savefig(path, dpi=dpi, pil_kwargs={"compress_level": 1})
    plt.close(figure)


def main(config: Config) -> None:
    dataset_cfg, report, backend = config.dataset, config.report, config.proposals.backend
    names = list(config.configurations)
    out = reports_dir(dataset_cfg.name)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)

    results = {name: read_configuration(results_dir(dataset_cfg.name, backend, name), name) for name in names}
    missing = [name for name, r in results.items() if r.metrics is None]
    if missing:
        logger.warning("results missing for configuration(s) %s: marked in the report", missing)
    t11 = table11(list(results.values()), report.bootstrap_resamples, report.seed)
    t11.to_csv(out / "table11.csv", index=False)
    write_table(display_table(t11, "configuration", SUMMARY_METRICS, list(TABLE11_COUNTS)), out / "table11",
                f"Best mask per weight configuration and the topmost mask ({percent_text(CONFIDENCE)} bootstrap "
                f"intervals)")

    instances_csv = proposal_quality_paths(dataset_cfg.name, backend)[1]
    instances = pd.read_csv(instances_csv, dtype={"frame_id": str}) if instances_csv.is_file() else pd.DataFrame(
        columns=["frame_id", "visible_fraction", *METRICS])
    t1 = table1(instances, MIN_VISIBLE_FRACTION, report.bootstrap_resamples, report.seed)
    t1.to_csv(out / "table1.csv", index=False)
    write_table(display_table(t1, "instances", METRICS, ["count"]), out / "table1",
                f"Proposal quality of the {backend} proposer: best proposal per ground-truth object")

    present = {name: r for name, r in results.items() if r.metrics is not None}
    per_frame = pd.concat([r.per_frame.assign(configuration=name) for name, r in present.items()], ignore_index=True) \
        if present else pd.DataFrame()
    per_frame.to_csv(out / "per_frame.csv", index=False)

    save(metrics_figure(t11, CONFIDENCE), figures / "metrics.png")
    distances = {name: r.per_frame["best_edge_dist_px"].dropna().to_numpy() if "best_edge_dist_px" in r.per_frame
                 else np.array([]) for name, r in present.items()}
    save(border_distance_figure(distances), figures / "border_distance.png")
    border = border_distance_summary(distances)
    border.to_csv(out / "border_distance.csv", index=False)
    overlay_name, ranked_name = report.overlay_configuration, report.ranked_configuration
    if overlay_name in present:
        dataset = open_dataset(dataset_cfg)
        panels = overlay_panels(dataset, present, overlay_name, report.overlay_frames,
                                proposals_dir(dataset_cfg.name, backend), config_hash(proposer_identity(config.proposals)))
        save(overlay_montage(panels, f"best mask ({overlay_name}) vs topmost mask"), figures / "overlays.png", dpi=90)
    ranked_path = results_dir(dataset_cfg.name, backend, ranked_name) / "ranked_candidates.csv"
    if ranked_path.is_file() and ranked_name in present:
        ranked = pd.read_csv(ranked_path)
        frame_id = ranked_frame_id(config.output.ranked_frame, list(present[ranked_name].per_frame["frame_id"]))
        save(ranked_candidates_figure(ranked, ranked_name, frame_id), figures / "ranked_candidates.png")

    page = report_page(dataset_cfg.name, backend, out, missing, border, overlay_name, ranked_name)
    (out / "README.md").write_text(page)
    (out / "report_summary.json").write_text(json.dumps({"configurations": names,
                                                         "missing": missing}, indent=1) + "\n")
    logger.info("report for %s / %s written to %s (%d configurations, %d missing)",
                dataset_cfg.name, backend, out, len(names), len(missing))


if __name__ == "__main__":
    run_stage(main, __file__)
