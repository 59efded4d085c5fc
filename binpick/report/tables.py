"""The report's tables: thesis Table 11 (per weight configuration and the topmost mask) and
Table 1 (proposal quality), with 95 % bootstrap confidence intervals over frames.

The thesis reported point averages of 30 frames; differences of 0.02 between its rows may
be noise. Each interval here is the 2.5-97.5 percentile of the mean over `n_resamples`
resamples of the evaluated frames (with replacement, seeded). With no evaluated frame a
mean and its interval are undefined (NaN, printed as "undefined"), never zero; so is the
pickable rate without a frame of known visibility.

Table 11's columns: `configuration`, per metric of `SUMMARY_METRICS` the mean and its
`_low`, `_high` bounds, the counts `TABLE11_COUNTS` of the metrics JSON, and `missing`.
Table 1's metrics are `METRICS`.
"""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from binpick.core.evaluation import METRICS, PICKABLE_MIN_IOU, PICKABLE_VISIBLE_FRACTION
from binpick.data.datasets import spread_frame_ids
from binpick.proposals.cache import load_frame_proposals
from binpick.proposals.records import decode_mask
from binpick.report.figures import BORDER_TOUCH_PX, OverlayPanel, percent_text
from binpick.scoring.scorer import SUMMARY_METRICS

TABLE11_COUNTS = ("frames_evaluated", "frames_pickability_unknown", "frames_no_candidate")  # from the metrics JSON
TOPMOST = "topmost mask"
CONFIDENCE = 0.95  # of the bootstrap intervals


def bootstrap_mean(values: np.ndarray, n_resamples: int, seed: int) -> tuple[float, float, float]:
    """(mean, low, high) of `values` (n,) with a percentile bootstrap interval; NaNs are dropped.

    All three are NaN when no value is left.
    """
    values = np.asarray(values, dtype=np.float64)
    values = values[~np.isnan(values)]
    if values.size == 0:
        return float("nan"), float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, values.size, (n_resamples, values.size))].mean(axis=1)
    alpha = (1 - CONFIDENCE) / 2
    return float(values.mean()), float(np.quantile(means, alpha)), float(np.quantile(means, 1 - alpha))


@dataclass(frozen=True)
class ConfigurationResult:
    """What the score stage wrote for one weight configuration (None: files missing)."""

    name: str
    metrics: dict | None
    per_frame: pd.DataFrame | None


def read_configuration(folder: Path, name: str) -> ConfigurationResult:
    """The metrics and per-frame table of configuration `name` in its results `folder`; missing or
    unreadable files give None."""
    folder = Path(folder)
    try:
        metrics = json.loads((folder / "metrics.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        metrics = None
    try:
        per_frame = pd.read_csv(folder / "per_frame.csv", dtype={"frame_id": str})  # ids such as 000012 stay text
    except (FileNotFoundError, pd.errors.EmptyDataError):
        per_frame = None
    if metrics is None or per_frame is None:
        return ConfigurationResult(name, None, None)
    return ConfigurationResult(name, metrics, per_frame)


def _row(configuration: str, per_frame: pd.DataFrame, who: str, metrics: dict, n_resamples: int, seed: int) -> dict:
    """Table 11's row of one choice (`who`: "best" or "topmost") from the score stage's per-frame
    table (`binpick.scoring.scorer.per_frame_table`; a metric is NaN where a frame does not
    define it, and is left out of its mean) and metrics JSON (the counts)."""
    row: dict = {"configuration": configuration, "missing": False}
    for m in SUMMARY_METRICS:
        column = f"{who}_pickable" if m == "pickable_rate" else f"{who}_{m}"
        values = per_frame[column].to_numpy(dtype=np.float64)
        row[m], row[f"{m}_low"], row[f"{m}_high"] = bootstrap_mean(values, n_resamples, seed)
    for count in TABLE11_COUNTS:
        row[count] = int(metrics[count])
    return row


def table11(results: list[ConfigurationResult], n_resamples: int, seed: int) -> pd.DataFrame:
    """One row per configuration (in the given order) plus the topmost mask; a missing
    configuration is a row with `missing` True and undefined metrics."""
    rows = []
    for result in results:
        if result.metrics is None:
            rows.append({"configuration": result.name, "missing": True})
            continue
        rows.append(_row(result.name, result.per_frame, "best", result.metrics, n_resamples, seed))
    present = [r for r in results if r.metrics is not None]
    if present:  # the topmost mask does not depend on the weights: any configuration's file has it
        rows.append(_row(TOPMOST, present[0].per_frame, "topmost", present[0].metrics, n_resamples, seed))
    else:
        rows.append({"configuration": TOPMOST, "missing": True})
    columns = ["configuration", *(f"{m}{s}" for m in SUMMARY_METRICS for s in ("", "_low", "_high")),
               *TABLE11_COUNTS, "missing"]
    return pd.DataFrame(rows).reindex(columns=columns)


def table1(instances: pd.DataFrame, min_visible: float, n_resamples: int, seed: int) -> pd.DataFrame:
    """Proposal quality: mean best IoU/precision/recall/F1 over ground-truth instances (all, and
    those at least `min_visible` visible), intervals from resampling frames."""
    rows = []
    for label, subset in (("all instances", instances),
                          (f"instances >= {min_visible:.0%} visible",
                           instances[instances["visible_fraction"].isna() | (instances["visible_fraction"] >= min_visible)])):
        row: dict = {"instances": label, "count": len(subset)}
        for m in METRICS:
            row[m], row[f"{m}_low"], row[f"{m}_high"] = _frame_bootstrap(subset, m, n_resamples, seed)
        rows.append(row)
    return pd.DataFrame(rows)


def _frame_bootstrap(instances: pd.DataFrame, metric: str, n_resamples: int, seed: int) -> tuple[float, float, float]:
    """Mean over instances with an interval from resampling whole frames (instances of a frame are not independent)."""
    if instances.empty:
        return float("nan"), float("nan"), float("nan")
    sums = instances.groupby("frame_id")[metric].agg(["sum", "count"])
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(sums), (n_resamples, len(sums)))
    means = sums["sum"].to_numpy()[picks].sum(axis=1) / sums["count"].to_numpy()[picks].sum(axis=1)
    alpha = (1 - CONFIDENCE) / 2
    return float(instances[metric].mean()), float(np.quantile(means, alpha)), float(np.quantile(means, 1 - alpha))


def format_interval(mean: float, low: float, high: float) -> str:
    """'0.853 [0.812, 0.890]', or 'undefined' when the mean is NaN."""
    if np.isnan(mean):
        return "undefined"
    return f"{mean:.3f} [{low:.3f}, {high:.3f}]"


def display_table(table: pd.DataFrame, label_column: str, metrics: tuple[str, ...], extra: list[str]) -> pd.DataFrame:
    """Human-readable version: one 'mean [low, high]' column per metric; missing rows say so."""
    out = pd.DataFrame({label_column: table[label_column]})
    missing = table["missing"].fillna(False).astype(bool) if "missing" in table else pd.Series(False, index=table.index)
    for m in metrics:
        out[m] = [("missing" if gap else format_interval(r[m], r[f"{m}_low"], r[f"{m}_high"]))
                  for gap, (_, r) in zip(missing, table.iterrows())]
    for column in extra:
        out[column] = ["missing" if gap else (int(v) if pd.notna(v) else "") for gap, v in zip(missing, table[column])]
    return out


def write_table(display: pd.DataFrame, stem: Path, caption: str) -> None:
    """`stem`.md (Markdown), `stem`.tex (LaTeX) of a display table."""
    stem.with_suffix(".md").write_text(display.to_markdown(index=False) + "\n")
    stem.with_suffix(".tex").write_text(display.to_latex(index=False, caption=caption, escape=True))


def overlay_panels(dataset, results: dict[str, "ConfigurationResult"], configuration: str, n_frames: int, cache_dir: Path,
                   proposer_hash: str) -> list[OverlayPanel]:
    """Best (of `configuration`) and topmost masks of `n_frames` frames spread over the dataset."""
    per_frame = results[configuration].per_frame.set_index("frame_id")
    panels = []
    for frame_id in spread_frame_ids(dataset.frame_ids, n_frames):
        frame = dataset.load(frame_id)
        records = load_frame_proposals(cache_dir, frame, proposer_hash).records
        row = per_frame.loc[frame.frame_id]
        chosen = {}
        for who in ("best", "topmost"):
            mask_id = row.get(f"{who}_mask_id")
            chosen[who] = None if pd.isna(mask_id) else decode_mask(records[int(mask_id)])
        panels.append(OverlayPanel(
            frame.frame_id, frame.rgb, chosen["best"], chosen["topmost"],
            [i.mask for i in frame.instances or ()],
            None if pd.isna(row.get("best_iou")) else float(row["best_iou"]),
            None if pd.isna(row.get("topmost_iou")) else float(row["topmost_iou"]),
        ))
    return panels


FIGURES = (
    ("metrics.png", "Mean IoU, precision, recall, F1 and pickable rate per configuration, {confidence} bootstrap "
                    "intervals over frames."),
    ("overlays.png", "Best mask of {overlay} against the topmost mask, ground-truth objects outlined (thesis figures 18-21)."),
    ("ranked_candidates.png", "The top candidates of one frame under {ranked}, each term's weighted contribution (thesis figures 14-15)."),
    ("border_distance.png", "Distance of the chosen best masks to the image border per configuration (thesis figure 16)."),
)


def report_page(dataset: str, backend: str, out: Path, missing: list[str], border: pd.DataFrame,
                overlay: str, ranked: str) -> str:
    """`reports/<dataset>/README.md`: the tables and the figures on one page."""
    lines = [f"# Results: dataset `{dataset}`, proposer `{backend}`", "",
             "Generated by the `report` stage (`dvc repro`); every number comes from this run.", ""]
    if missing:
        lines += [f"**Missing results** for configuration(s) {', '.join(f'`{m}`' for m in missing)}: "
                  "their rows are marked `missing`; run their score stages.", ""]
    lines += ["## Table 11: best mask per weight configuration, and the topmost mask", "",
              f"Means over the evaluated frames with {percent_text(CONFIDENCE)} bootstrap intervals over frames "
              "(`undefined` where no frame could be evaluated). `pickable_rate`: share of frames whose chosen mask "
              f"is an object at least {percent_text(PICKABLE_VISIBLE_FRACTION)} visible (IoU >= {PICKABLE_MIN_IOU:g} "
              "with it); frames whose ground truth gives no visible fractions are left out of it and counted in "
              "`frames_pickability_unknown`.", "",
              (out / "table11.md").read_text(), "",
              "## Table 1: proposal quality", "",
              "Per ground-truth object, the best IoU any proposal reaches (and that proposal's precision, "
              "recall, F1), averaged over objects; intervals from resampling frames.", "",
              (out / "table1.md").read_text(), "",
              "## Distance of the chosen mask to the image border", "",
              f"Frames whose chosen best mask lies within {BORDER_TOUCH_PX:g} px of the image border, and the median "
              "distance:", "",
              border.to_markdown(index=False, floatfmt=".3f") if len(border) else "(no results)", "",
              "## Figures", ""]
    captions = {"overlay": f"`{overlay}`", "ranked": f"`{ranked}`", "confidence": percent_text(CONFIDENCE)}
    for name, caption in FIGURES:
        if (out / "figures" / name).is_file():
            lines += [caption.format(**captions), "", f"![{name}](figures/{name})", ""]
    lines += ["Tables as CSV and LaTeX: `table11.csv`, `table11.tex`, `table1.csv`, `table1.tex`; "
              "per frame and configuration: `per_frame.csv`.", ""]
    return "\n".join(lines)
