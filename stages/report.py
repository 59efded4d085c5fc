"""Stage `report`: the thesis's tables and figures for the configured dataset, in `reports/<dataset>/`.

    python stages/report.py
    python stages/report.py dataset=sileane dataset.root=/path/to/sileane/brick

Reads the score stages' results (`results/<dataset>/<backend>/<configuration>/`, and
`.../without_prefilter/<configuration>/`), the proposal-quality tables and the cached
proposals; writes thesis Tables 1-5 and 11 (Markdown, CSV, LaTeX, 95 % bootstrap intervals
where a table averages over frames), the comparison with the thesis's published numbers,
the per-frame table, the figures and `README.md`, which shows it all. A configuration
whose results are missing is marked, the rest renders.
"""

import json
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from binpick.core.code import code_and_libraries_sha256
from binpick.core.compose import run_stage
from binpick.core.config import Config
from binpick.core.evaluation import METRICS
from binpick.core.figures import figure_png
from binpick.core.memo import Memo
from binpick.core.paths import (
    TABLES,
    TUNED,
    cell_shift_paths,
    episode_paths,
    pick_paths,
    proposal_quality_paths,
    proposals_dir,
    reports_dir,
    results_dir,
    score_metrics_path,
    trial_paths,
    tune_paths,
)
from binpick.data.capture import CaptureDataset
from binpick.data.datasets import open_dataset, spread_frame_ids
from binpick.data.sileane import SileaneDataset
from binpick.picking.evaluation import read_pick_poses
from binpick.proposals.cache import config_hash
from binpick.proposals.identity import proposer_identity
from binpick.proposals.quality import MIN_VISIBLE_FRACTION
from binpick.report.figures import (
    border_distance_figure,
    border_distance_summary,
    cell_shift_figure,
    metrics_figure,
    overlay_montage,
    percent_text,
    ranked_candidates_figure,
)
from binpick.report.tables import (
    CELL_SHIFT_METRICS,
    CELL_SHIFT_SHOWN,
    CONFIDENCE,
    POSE_METRICS,
    TABLE11_COUNTS,
    TRIAL_METRICS,
    TUNING_METRICS,
    ConfigurationResult,
    PickResults,
    best_and_topmost_table,
    bin_clearing_table,
    cell_shift_display,
    cell_shift_section,
    cell_shift_summary,
    cell_shift_summary_display,
    cell_shift_table,
    display_table,
    overlay_panels,
    point_display,
    prefilter_label,
    read_configuration,
    read_json,
    read_trials,
    report_page,
    table1,
    table2,
    table2_frame_id,
    table4,
    table4_frame_ids,
    table5,
    thesis_sections,
    tuning_section,
    tuning_table,
    write_table,
)
from binpick.report.thesis import read_thesis_numbers, thesis_comparison
from binpick.scoring.scorer import SUMMARY_METRICS, ranked_frame_id

logger = logging.getLogger(__name__)
TUNED_WORST_SHOWN = 6  # frames of the figure of the tuned configuration's worst choices
FIGURES_CODE = "binpick/report/figures.py"  # its import closure draws the report's figures


def write_both(table: pd.DataFrame, display: pd.DataFrame, stem: Path, caption: str) -> None:
    """A table as CSV (all columns, intervals as `_low`/`_high`) and its display form as Markdown and LaTeX."""
    table.to_csv(stem.with_suffix(".csv"), index=False)
    write_table(display, stem, caption)


def proposal_tables(config: Config, out: Path, frame_ids: list[str]) -> pd.DataFrame:
    """Tables 1 and 2 from the proposal-quality stage's per-instance table; returns Table 1."""
    report, backend = config.report, config.proposals.backend
    instances_csv = proposal_quality_paths(config.dataset.name, backend)[1]
    instances = (
        pd.read_csv(instances_csv, dtype={"frame_id": str})
        if instances_csv.is_file()
        else pd.DataFrame(columns=["frame_id", "instance_id", "visible_fraction", "proposal_index", *METRICS])
    )
    t1 = table1(instances, MIN_VISIBLE_FRACTION, report.bootstrap_resamples, report.seed)
    write_both(
        t1,
        display_table(t1, "instances", METRICS, ["count"]),
        out / "table1",
        f"Proposal quality of the {backend} proposer: best proposal per ground-truth object",
    )
    frame = table2_frame_id(frame_ids, report.table2_frame)
    t2 = table2(instances, frame)
    write_both(
        t2, point_display(t2, ""), out / "table2", f"Best {backend} proposal per ground-truth object of frame {frame}"
    )
    return t1


def choice_tables(
    config: Config,
    out: Path,
    results: dict[str, ConfigurationResult],
    unfiltered: dict[str, ConfigurationResult],
    picks: PickResults,
    frame_ids: list[str],
) -> dict[int, pd.DataFrame]:
    """Tables 11 (with the pick and trial stages' `picks`), 3, 4 and 5 from the score stages'
    results; returns Tables 11 and 3."""
    report = config.report
    counts = list(TABLE11_COUNTS)
    interval_text = f"{percent_text(CONFIDENCE)} bootstrap intervals"
    t11 = best_and_topmost_table(list(results.values()), report.bootstrap_resamples, report.seed, picks)
    write_both(
        t11,
        display_table(
            t11, "configuration", (*SUMMARY_METRICS, *POSE_METRICS, *TRIAL_METRICS), [*counts, "frames_no_pose"]
        ),
        out / "table11",
        f"Best mask per weight configuration and the topmost mask, their pick poses and "
        f"pick trials, and the oracle's trials ({interval_text})",
    )
    t3 = best_and_topmost_table(list(unfiltered.values()), report.bootstrap_resamples, report.seed)
    write_both(
        t3,
        display_table(t3, "configuration", SUMMARY_METRICS, counts),
        out / "table3",
        f"Without the pre-filter: best mask and topmost mask, every proposal a candidate ({interval_text})",
    )
    first = next(iter(unfiltered.values()))
    t4 = (
        table4(first.per_frame, table4_frame_ids(frame_ids, report.table4_frames, report.table4_frame_count))
        if first.per_frame is not None
        else pd.DataFrame()
    )
    write_both(
        t4, point_display(t4, "undefined"), out / "table4", "The topmost mask per frame, every proposal a candidate"
    )
    label = prefilter_label(config.filter)
    t5 = pd.concat(
        [
            table5(results[name], unfiltered[name], label, report.bootstrap_resamples, report.seed)
            for name in unfiltered
        ],
        ignore_index=True,
    )
    display = display_table(t5, "masks", ("candidates", *SUMMARY_METRICS), counts)
    display.insert(1, "choice", t5["choice"])
    write_both(t5, display, out / "table5", f"What the pre-filter does ({interval_text})")
    return {11: t11, 3: t3}


def write_figure(memo: Memo, code: str, path: Path, dpi: int, draw: Callable[..., Figure], *inputs: object) -> None:
    """Write the PNG of `draw(*inputs)` to `path`; from the store of results computed once when
    the same inputs were drawn before with the same figure code (`code`: the SHA-256 of
    FIGURES_CODE's import closure; binpick/core/memo.py)."""
    key = {"figure": path.name, "draw": draw.__name__, "inputs": inputs, "dpi": dpi, "code": code}
    path.write_bytes(memo.get("report_figure", key, lambda: figure_png(draw(*inputs), dpi)))


def draw_figures(
    config: Config,
    dataset: SileaneDataset | CaptureDataset,
    figures: Path,
    t11: pd.DataFrame,
    present: dict[str, ConfigurationResult],
    poses: dict[str, pd.DataFrame | None],
    cell_shift: pd.DataFrame | None,
) -> pd.DataFrame:
    """The six figures (the cell shift's when its rows are there); returns the border-distance summary."""
    dataset_cfg, report, backend = config.dataset, config.report, config.proposals.backend
    memo, code = Memo(), code_and_libraries_sha256(FIGURES_CODE)
    write_figure(memo, code, figures / "metrics.png", 110, metrics_figure, t11, CONFIDENCE)
    if cell_shift is not None:
        shift = (cell_shift, CELL_SHIFT_SHOWN, CONFIDENCE)
        write_figure(memo, code, figures / "cell_shift.png", 110, cell_shift_figure, *shift)
    distances = {
        name: r.per_frame["best_edge_dist_px"].dropna().to_numpy()
        if "best_edge_dist_px" in r.per_frame
        else np.array([])
        for name, r in present.items()
    }
    write_figure(memo, code, figures / "border_distance.png", 110, border_distance_figure, distances)
    overlay_name, ranked_name = report.overlay_configuration, report.ranked_configuration
    cache_dir, proposer_hash = (
        proposals_dir(dataset_cfg.name, backend),
        config_hash(proposer_identity(config.proposals)),
    )
    if overlay_name in present:
        panels = overlay_panels(
            dataset,
            present[overlay_name].per_frame,
            spread_frame_ids(dataset.frame_ids, report.overlay_frames),
            cache_dir,
            proposer_hash,
            poses.get(overlay_name),
        )
        title = f"best mask ({overlay_name}) vs topmost mask"
        write_figure(memo, code, figures / "overlays.png", 90, overlay_montage, panels, title)
    if TUNED in present:
        tuned = present[TUNED].per_frame
        worst = tuned.sort_values(["best_pickable", "best_f1"], kind="stable").dropna(subset=["best_f1"])
        panels = overlay_panels(
            dataset, tuned, worst["frame_id"].tolist()[:TUNED_WORST_SHOWN], cache_dir, proposer_hash, None
        )
        title = (
            f"{TUNED} (cross-validated): its {int((tuned['best_pickable'] == 0).sum())} "
            f"not pickable choices, then the lowest F1, vs the topmost mask"
        )
        write_figure(memo, code, figures / "tuned_worst.png", 90, overlay_montage, panels, title)
    ranked_path = results_dir(dataset_cfg.name, backend, ranked_name) / "ranked_candidates.csv"
    if ranked_path.is_file() and ranked_name in present:
        frame_id = ranked_frame_id(config.output.ranked_frame, list(present[ranked_name].per_frame["frame_id"]))
        ranked = pd.read_csv(ranked_path)
        write_figure(
            memo, code, figures / "ranked_candidates.png", 110, ranked_candidates_figure, ranked, ranked_name, frame_id
        )
    logger.info("figures: %s", memo.summary())
    return border_distance_summary(distances)


def write_tuning_clearing_and_comparison(config: Config, out: Path, results: dict, project_tables: dict) -> None:
    """The tuning table (tuned against `tune.baseline`), the bin-clearing table and the
    comparison with the thesis's numbers, in `out`."""
    tuning = tuning_table(results, config.tune.baseline, config.report.bootstrap_resamples, config.report.seed)
    write_both(
        tuning,
        display_table(
            tuning, "configuration", (*TUNING_METRICS, *(f"{m}_diff" for m in TUNING_METRICS)), ["frames_evaluated"]
        ),
        out / "tuning",
        f"Best mask per configuration and the cross-validated tuned weights; difference to "
        f"{config.tune.baseline} with paired {percent_text(CONFIDENCE)} bootstrap intervals",
    )
    clearing = bin_clearing_table(
        {name: read_json(episode_paths(config.proposals.backend, name)[2]) for name in config.episodes.configurations}
    )
    write_both(
        clearing,
        clearing.round(3),
        out / "bin_clearing",
        "Bin-clearing episodes on the generator's scenes, per weight configuration",
    )
    comparison = thesis_comparison(read_thesis_numbers(), project_tables)
    comparison.to_csv(out / "thesis_comparison.csv", index=False)
    (out / "thesis_comparison.md").write_text(comparison.to_markdown(index=False, floatfmt=".3f") + "\n")


def write_cell_shift(config: Config, out: Path) -> pd.DataFrame | None:
    """The cell-shift table (every configuration, CSV; CELL_SHIFT_SHOWN on the page), returned;
    None when the score stage's cell-shift rows are missing (the page says so)."""
    path = cell_shift_paths(config.proposals.backend)[0]
    if not path.is_file():
        logger.warning("%s is missing: the report's cell-shift section says so (run the score stage)", path)
        return None
    frames = pd.read_csv(path, dtype={"frame_id": str})
    resamples, seed, baseline = config.report.bootstrap_resamples, config.report.seed, config.tune.baseline
    table = cell_shift_table(frames, resamples, seed)
    write_both(
        table,
        cell_shift_display(table, CELL_SHIFT_SHOWN),
        out / "cell_shift",
        f"The cell-shift benchmark: {', '.join(CELL_SHIFT_METRICS)} of the best mask per setting",
    )
    summary = cell_shift_summary(frames, table, baseline, resamples, seed)
    write_both(
        summary,
        cell_shift_summary_display(summary, baseline),
        out / "cell_shift_summary",
        f"The cell-shift benchmark over every shifted setting together, and the difference to {baseline}",
    )
    return table


def write_per_frame(out: Path, present: dict) -> None:
    """`per_frame.csv`: every present configuration's per-frame rows, with its name."""
    per_frame = (
        pd.concat([r.per_frame.assign(configuration=name) for name, r in present.items()], ignore_index=True)
        if present
        else pd.DataFrame()
    )
    per_frame.to_csv(out / "per_frame.csv", index=False)


def read_score_results(config: Config, names: list[str]) -> tuple[dict, dict, dict | None, list[str]]:
    """The score stage's results of the configurations `names` (with `tuned`'s unless the tune
    stage could not tune), those without the pre-filter, the tune stage's folds (None when
    absent), and the names of the configurations whose results are missing."""
    dataset, backend = config.dataset.name, config.proposals.backend
    results = {
        name: read_configuration(
            results_dir(dataset, backend, name) / "per_frame.csv", score_metrics_path(dataset, backend, name), name
        )
        for name in names
    }
    folds = read_json(tune_paths(dataset, backend)["folds"])
    if folds is None or "skipped" not in folds:  # a tune stage that could not tune says why in the tuning section
        tuned = tune_paths(dataset, backend)
        results[TUNED] = read_configuration(tuned["per_frame"], tuned["metrics"], TUNED)
    unfiltered = {
        name: read_configuration(
            results_dir(dataset, backend, name, True) / "per_frame.csv",
            score_metrics_path(dataset, backend, name, True),
            name,
        )
        for name in config.without_prefilter
    }
    missing = [name for name, r in results.items() if r.metrics is None]
    missing += [f"{name} (without the pre-filter)" for name, r in unfiltered.items() if r.metrics is None]
    if missing:
        logger.warning("results missing for configuration(s) %s: marked in the report", missing)
    return results, unfiltered, folds, missing


def report_sections(
    config: Config, out: Path, frame_ids: list[str], folds: dict | None, cell_shift_missing: bool
) -> list[str]:
    """The page's sections after its head: the thesis's tables, the tuning (when the tune stage
    wrote folds) and the cell shift."""
    sections = thesis_sections(
        out,
        table2_frame_id(frame_ids, config.report.table2_frame),
        list(config.without_prefilter),
        prefilter_label(config.filter),
        config.proposals,
        len(frame_ids),
    )
    if folds is not None:
        sections += tuning_section(out, config.tune.baseline, folds)
    return sections + cell_shift_section(
        out, config.cell_shift.scenes, CELL_SHIFT_SHOWN, CONFIDENCE, config.tune.baseline, cell_shift_missing
    )


def main(config: Config) -> None:
    dataset_cfg, report, backend = config.dataset, config.report, config.proposals.backend
    names = list(config.configurations)  # in DVC, tracked through the score stage's configurations.json
    out = reports_dir(dataset_cfg.name)
    tables = out / TABLES
    for folder in (tables, out / "figures"):
        folder.mkdir(parents=True, exist_ok=True)
    dataset = open_dataset(dataset_cfg)
    frame_ids = dataset.frame_ids

    results, unfiltered, folds, missing = read_score_results(config, names)
    picks = PickResults(
        {name: read_pick_poses(pick_paths(dataset_cfg.name, backend, name)[0]) for name in names},
        {name: read_trials(trial_paths(dataset_cfg.name, backend, name)[0]) for name in names},
        read_trials(trial_paths(dataset_cfg.name, backend, None)[0]),
    )
    project_tables = {
        1: proposal_tables(config, tables, frame_ids),
        **choice_tables(config, tables, results, unfiltered, picks, frame_ids),
    }
    write_tuning_clearing_and_comparison(config, tables, results, project_tables)
    cell_shift = write_cell_shift(config, tables)

    present = {name: r for name, r in results.items() if r.metrics is not None}
    write_per_frame(tables, present)
    border = draw_figures(config, dataset, out / "figures", project_tables[11], present, picks.poses, cell_shift)
    border.to_csv(tables / "border_distance.csv", index=False)

    sections = report_sections(config, out, frame_ids, folds, cell_shift is None)
    page = report_page(
        dataset_cfg.name,
        backend,
        out,
        missing,
        border,
        report.overlay_configuration,
        report.ranked_configuration,
        sections,
        config.episodes,
    )
    (out / "README.md").write_text(page)
    (out / "report_summary.json").write_text(json.dumps({"configurations": names, "missing": missing}, indent=1) + "\n")
    logger.info(
        "report for %s / %s written to %s (%d configurations, %d missing)",
        dataset_cfg.name,
        backend,
        out,
        len(names),
        len(missing),
    )


if __name__ == "__main__":
    run_stage(main, __file__)
