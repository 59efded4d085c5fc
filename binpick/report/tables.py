"""The report's tables: thesis Tables 1-5 and 11, with 95 % bootstrap confidence intervals over
frames where a table averages over frames, and the one-page report.

- Table 1: proposal quality, the best proposal per ground-truth object (`table1`).
- Table 2: the same per object of one frame (`table2`).
- Table 3: best and topmost mask without the pre-filter (`best_and_topmost_table` of the
  runs without it).
- Table 4: the topmost mask per frame, without the pre-filter (`table4`).
- Table 5: what the pre-filter does to the candidates and the chosen masks (`table5`).
- Table 11: best mask per weight configuration and the topmost mask (`best_and_topmost_table`).

The thesis reported point averages of 30 frames; differences of 0.02 between its rows may
be noise. Each interval here is the 2.5-97.5 percentile of the mean over `n_resamples`
resamples of the evaluated frames (with replacement, seeded). With no evaluated frame a
mean and its interval are undefined (NaN, printed as "undefined"), never zero; so is the
pickable rate without a frame of known visibility.

Table 11's columns: `configuration`, per metric of `SUMMARY_METRICS` the mean and its
`_low`, `_high` bounds, the counts `TABLE11_COUNTS` of the metrics JSON, and `missing`.
Table 1's metrics are `METRICS`.
"""

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from binpick.core.config import ConfigValueError, EpisodesConfig, FilterConfig, ProposalsConfig
from binpick.core.evaluation import METRICS, PICKABLE_MIN_IOU, PICKABLE_VISIBLE_FRACTION
from binpick.core.frame import Frame
from binpick.core.paths import TABLES
from binpick.data.datasets import spread_frame_ids
from binpick.picking.answer import APPROACH_ARROW_M
from binpick.proposals.cache import load_frame_proposals
from binpick.proposals.records import decode_mask
from binpick.report.figures import BORDER_TOUCH_PX, OverlayPanel, percent_text
from binpick.scoring.scorer import SUMMARY_METRICS
from binpick.trial import ATTACHED as TRIAL_HELD
from binpick.trial import ORACLE as TRIAL_ORACLE

TABLE11_COUNTS = ("frames_evaluated", "frames_pickability_unknown", "frames_no_candidate")  # from the metrics JSON
TOPMOST = "topmost mask"
POSE_METRICS = {  # Table 11's pick-pose columns (binpick/picking/evaluation.py): pick_poses.csv column, statistic
    "contact_on_object": ("on_object", "mean"),  # share of frames whose contact lies on the matched object
    "surface_distance_mm": ("surface_distance_mm", "median"),  # contact point to the posed mesh surface
    "normal_error_deg": ("normal_error_deg", "median"),  # estimated normal against the mesh's face normal
}
TRIAL_METRICS = ("pick_success", "wrong_object", "disturbance_mm")  # Table 11's physics-trial columns
ORACLE = "oracle: most visible, topmost object"  # Table 11's row of the oracle's trials
THESIS_TABLE2_FRAME_INDEX = 8  # brick_0_008, the thesis's Table 2 frame, is the ninth of its object folder
CONFIDENCE = 0.95  # of the bootstrap intervals


def bootstrap_mean(
    values: np.ndarray, n_resamples: int, seed: int, statistic: str = "mean"
) -> tuple[float, float, float]:
    """(statistic, low, high) of `values` (n,) with a percentile bootstrap interval; NaNs are dropped.

    `statistic` is "mean" or "median" (of the values and of each resample). All three are
    NaN when no value is left.
    """
    reduce = {"mean": np.mean, "median": np.median}[statistic]
    values = np.asarray(values, dtype=np.float64)
    values = values[~np.isnan(values)]
    if values.size == 0:
        return float("nan"), float("nan"), float("nan")
    resampled = reduce(values[resample_indices(values.size, n_resamples, seed)], axis=1)
    alpha = (1 - CONFIDENCE) / 2
    low, high = np.quantile(resampled, [alpha, 1 - alpha])
    return float(reduce(values)), float(low), float(high)


@functools.lru_cache(maxsize=16)
def resample_indices(size: int, n_resamples: int, seed: int) -> np.ndarray:
    """The bootstrap's resamples of `size` values, (n_resamples, size) indices drawn with
    `seed`: every table of the report resamples its frames the same way, drawn once per size."""
    indices = np.random.default_rng(seed).integers(0, size, (n_resamples, size))
    indices.flags.writeable = False
    return indices


@dataclass(frozen=True)
class ConfigurationResult:
    """What the score stage wrote for one weight configuration (None: files missing)."""

    name: str
    metrics: dict | None
    per_frame: pd.DataFrame | None


def read_json(path: Path) -> dict | None:
    """A stage's JSON summary; None when it is missing or unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def read_configuration(per_frame_csv: Path, metrics_json: Path, name: str) -> ConfigurationResult:
    """The metrics and per-frame table of configuration `name` (the score or tune stage's
    `per_frame.csv` and metrics JSON); missing or unreadable files give None."""
    metrics = read_json(metrics_json)
    try:
        per_frame = pd.read_csv(per_frame_csv, dtype={"frame_id": str})  # ids such as 000012 stay text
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


def pose_metrics(poses: pd.DataFrame | None, who: str, n_resamples: int, seed: int) -> dict:
    """The POSE_METRICS of one choice (`who`) from a `pick_poses.csv` (None:
    missing, all undefined), with intervals, and `frames_no_pose`."""
    row: dict = {}
    rows = poses[poses["choice"] == who] if poses is not None else pd.DataFrame(columns=["no_pose_reason"])
    for m, (column, statistic) in POSE_METRICS.items():
        values = rows[column].to_numpy(dtype=np.float64) if column in rows else np.array([])
        row[m], row[f"{m}_low"], row[f"{m}_high"] = bootstrap_mean(values, n_resamples, seed, statistic)
    row["frames_no_pose"] = int(rows["no_pose_reason"].notna().sum()) if poses is not None else np.nan
    return row


def trial_metrics(trials: pd.DataFrame | None, who: str, n_resamples: int, seed: int) -> dict:
    """The TRIAL_METRICS of one choice from a trial stage's `trial.csv` (binpick/trial/evaluation.py;
    None: missing, all undefined), with intervals: the success and wrong-object rates over its
    trials, and the median disturbance of the trials whose cup held a body."""
    rows = trials[trials["choice"] == who] if trials is not None else pd.DataFrame(columns=["outcome"])
    outcome = rows["outcome"]
    held = rows["disturbance_mm"][outcome.isin(TRIAL_HELD)] if trials is not None else pd.Series(dtype=float)
    row: dict = {}
    for m, values, statistic in (
        ("pick_success", outcome == "success", "mean"),
        ("wrong_object", outcome == "wrong_object", "mean"),
        ("disturbance_mm", held, "median"),
    ):
        row[m], row[f"{m}_low"], row[f"{m}_high"] = bootstrap_mean(
            values.to_numpy(np.float64), n_resamples, seed, statistic
        )
    return row


@dataclass(frozen=True)
class PickResults:
    """The trial stage's pose and trial files per configuration (None where missing), and the oracle's trials."""

    poses: dict[str, pd.DataFrame | None]
    trials: dict[str, pd.DataFrame | None]
    oracle_trials: pd.DataFrame | None


def best_and_topmost_table(
    results: list[ConfigurationResult], n_resamples: int, seed: int, picks: PickResults | None = None
) -> pd.DataFrame:
    """One row per configuration (in the given order) plus the topmost mask; a missing
    configuration is a row with `missing` True and undefined metrics. With `picks`, the
    POSE_METRICS and TRIAL_METRICS columns too, and a last row, the oracle's trials."""
    rows = []
    present = [r for r in results if r.metrics is not None]
    # the topmost mask does not depend on the weights: any configuration's files have it
    choices = [(r, r.name, "best") for r in results] + ([(present[0], TOPMOST, "topmost")] if present else [])
    for result, label, who in choices:
        if result.metrics is None:
            rows.append({"configuration": label, "missing": True})
            continue
        rows.append(_row(label, result.per_frame, who, result.metrics, n_resamples, seed))
        if picks is not None:
            rows[-1] |= pose_metrics(picks.poses.get(result.name), who, n_resamples, seed)
            rows[-1] |= trial_metrics(picks.trials.get(result.name), who, n_resamples, seed)
    if not present:
        rows.append({"configuration": TOPMOST, "missing": True})
    if picks is not None:
        rows.append(
            {
                "configuration": ORACLE,
                "missing": picks.oracle_trials is None,
                **trial_metrics(picks.oracle_trials, TRIAL_ORACLE, n_resamples, seed),
            }
        )
    metrics = [*SUMMARY_METRICS, *((*POSE_METRICS, *TRIAL_METRICS) if picks is not None else ())]
    columns = [
        "configuration",
        *(f"{m}{s}" for m in metrics for s in ("", "_low", "_high")),
        *TABLE11_COUNTS,
        *(["frames_no_pose"] if picks is not None else []),
        "missing",
    ]
    return pd.DataFrame(rows).reindex(columns=columns)


def table1(instances: pd.DataFrame, min_visible: float, n_resamples: int, seed: int) -> pd.DataFrame:
    """Proposal quality: mean best IoU/precision/recall/F1 over ground-truth instances (all, and
    those at least `min_visible` visible), intervals from resampling frames."""
    rows = []
    for label, subset in (
        ("all instances", instances),
        (
            f"instances >= {min_visible:.0%} visible",
            instances[instances["visible_fraction"].isna() | (instances["visible_fraction"] >= min_visible)],
        ),
    ):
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


def _require_frames(frame_ids: list[str], requested: list[str], key: str) -> None:
    unknown = [f for f in requested if f not in frame_ids]
    if unknown:
        shown = ", ".join(frame_ids[:3]) + (", ..." if len(frame_ids) > 3 else "")
        raise ConfigValueError(
            f"config value {key}: {unknown} not frame(s) of the dataset ({len(frame_ids)} frames: {shown})"
        )


def table2_frame_id(frame_ids: list[str], requested: str | None) -> str | None:
    """The frame of Table 2: `requested` (`report.table2_frame`, checked), else the dataset's ninth
    frame, the counterpart of the thesis's brick_0_008 (its last with fewer); None without frames."""
    if requested is not None:
        _require_frames(frame_ids, [requested], "report.table2_frame")
        return requested
    return frame_ids[min(THESIS_TABLE2_FRAME_INDEX, len(frame_ids) - 1)] if frame_ids else None


def table4_frame_ids(frame_ids: list[str], requested: list[str], count: int) -> list[str]:
    """The frames of Table 4: `requested` (`report.table4_frames`, checked), else `count` evenly spaced."""
    if requested:
        _require_frames(frame_ids, list(requested), "report.table4_frames")
        return list(requested)
    return spread_frame_ids(frame_ids, count)


def table2(instances: pd.DataFrame, frame_id: str | None) -> pd.DataFrame:
    """Thesis Table 2: per ground-truth object of one frame, the best proposal's metrics, then their mean.

    `instances` is the proposal-quality stage's per-instance table (one row per object: its
    `instance_id`, `visible_fraction`, best `proposal_index` and `METRICS`). Rows in
    instance order, `object` as text; the last row, `mean`, averages the objects. A frame
    without ground-truth objects gives the `mean` row alone, undefined (NaN).
    """
    rows = instances[instances["frame_id"] == frame_id].sort_values("instance_id")
    table = pd.DataFrame(
        {
            "object": rows["instance_id"].astype(str),
            "visible_fraction": rows["visible_fraction"],
            "proposal_index": rows["proposal_index"].astype("Int64"),
            **{m: rows[m].astype(np.float64) for m in METRICS},
        }
    )
    mean = {
        "object": "mean",
        "visible_fraction": rows["visible_fraction"].mean(),
        **{m: rows[m].astype(np.float64).mean() for m in METRICS},
    }
    return pd.concat([table, pd.DataFrame([mean])], ignore_index=True).reindex(columns=list(table.columns))


def table4(per_frame: pd.DataFrame, frame_ids: list[str]) -> pd.DataFrame:
    """Thesis Table 4: the topmost mask per frame of `frame_ids` (in that order), then their mean.

    `per_frame` is a score stage's per-frame table (`binpick.scoring.scorer.per_frame_table`);
    metrics a frame does not define are NaN and left out of the mean.
    """
    rows = per_frame.set_index("frame_id").loc[frame_ids]
    columns = {"candidates": "candidates", **{f"topmost_{m}": m for m in METRICS}, "topmost_pickable": "pickable"}
    table = rows[list(columns)].rename(columns=columns).astype(np.float64).reset_index()
    table["candidates"] = table["candidates"].astype(int)
    mean = {"frame_id": "mean", **{c: table[c].mean() for c in columns.values()}}
    return pd.concat([table, pd.DataFrame([mean])], ignore_index=True)


def table5(
    prefiltered: ConfigurationResult, unfiltered: ConfigurationResult, prefilter_label: str, n_resamples: int, seed: int
) -> pd.DataFrame:
    """Thesis Table 5: what the pre-filter does, for one configuration (both results of the same name).

    Per setting (every proposal a candidate, then `prefilter_label`), the candidates per frame
    and the best mask's and the topmost mask's metrics (`SUMMARY_METRICS`, with intervals);
    a missing result gives rows with `missing` True.
    """
    rows = []
    for masks, result in (("all proposals", unfiltered), (prefilter_label, prefiltered)):
        for who, label in (("best", f"best ({result.name})"), ("topmost", TOPMOST)):
            if result.metrics is None:
                rows.append({"masks": masks, "choice": label, "missing": True})
                continue
            row = {
                "masks": masks,
                "choice": label,
                **_row(label, result.per_frame, who, result.metrics, n_resamples, seed),
            }
            candidates = bootstrap_mean(result.per_frame["candidates"].to_numpy(), n_resamples, seed)
            row["candidates"], row["candidates_low"], row["candidates_high"] = candidates
            rows.append(row)
    columns = [
        "masks",
        "choice",
        "candidates",
        "candidates_low",
        "candidates_high",
        *(f"{m}{s}" for m in SUMMARY_METRICS for s in ("", "_low", "_high")),
        *TABLE11_COUNTS,
        "missing",
    ]
    return pd.DataFrame(rows).reindex(columns=columns)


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
        out[m] = [
            ("missing" if gap else format_interval(r[m], r[f"{m}_low"], r[f"{m}_high"]))
            for gap, (_, r) in zip(missing, table.iterrows())
        ]
    for column in extra:
        out[column] = ["missing" if gap else (int(v) if pd.notna(v) else "") for gap, v in zip(missing, table[column])]
    return out


def point_display(table: pd.DataFrame, blank: str) -> pd.DataFrame:
    """Human-readable version of a table without intervals: whole numbers as integers, other
    numbers to 3 decimals, NaN as `blank`."""

    def text(value: object) -> object:
        if pd.isna(value):
            return blank
        if isinstance(value, (float, np.floating)):
            return str(int(value)) if float(value).is_integer() else f"{value:.3f}"
        return value

    return table.map(text)


def write_table(display: pd.DataFrame, stem: Path, caption: str) -> None:
    """`stem`.md (Markdown), `stem`.tex (LaTeX) of a display table."""
    stem.with_suffix(".md").write_text(display.to_markdown(index=False) + "\n")
    stem.with_suffix(".tex").write_text(display.to_latex(index=False, caption=caption, escape=True))


def read_trials(path: Path) -> pd.DataFrame | None:
    """A trial stage's `trial.csv` (binpick/trial/evaluation.py), None when missing."""
    try:
        return pd.read_csv(path, dtype={"frame_id": str, "settle_moved": str})
    except (FileNotFoundError, pd.errors.EmptyDataError):
        return None


def pick_marker(
    frame: Frame, poses: pd.DataFrame | None, who: str
) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """((u, v) of the contact point, (u, v) where the approach arrow starts: APPROACH_ARROW_M out
    along the normal) of a frame's `who` mask in `pick_poses.csv`; None without a pose."""
    if poses is None:
        return None
    rows = poses[(poses["frame_id"] == frame.frame_id) & (poses["choice"] == who) & poses["no_pose_reason"].isna()]
    if rows.empty:
        return None
    row = rows.iloc[0]
    point = row[["point_x_m", "point_y_m", "point_z_m"]].to_numpy(dtype=np.float64)
    normal = row[["normal_x", "normal_y", "normal_z"]].to_numpy(dtype=np.float64)
    start = frame.intrinsics.project((point + APPROACH_ARROW_M * normal)[None, :])[0]
    return (float(row["contact_u"]), float(row["contact_v"])), (float(start[0]), float(start[1]))


def overlay_panels(
    dataset,
    per_frame: pd.DataFrame,
    frame_ids: list[str],
    cache_dir: Path,
    proposer_hash: str,
    poses: pd.DataFrame | None,
) -> list[OverlayPanel]:
    """Best and topmost masks of frames `frame_ids` as a configuration's per-frame table
    (`per_frame`) chose them, with their pick points (`poses`: the configuration's
    `pick_poses.csv`, None: none drawn)."""
    per_frame = per_frame.set_index("frame_id")
    panels = []
    for frame_id in frame_ids:
        frame = dataset.load(frame_id)
        records = load_frame_proposals(cache_dir, frame, proposer_hash).records
        row = per_frame.loc[frame.frame_id]
        chosen = {}
        for who in ("best", "topmost"):
            mask_id = row.get(f"{who}_mask_id")
            chosen[who] = None if pd.isna(mask_id) else decode_mask(records[int(mask_id)])
        panels.append(
            OverlayPanel(
                frame.frame_id,
                frame.rgb,
                chosen["best"],
                chosen["topmost"],
                [i.mask for i in frame.instances or ()],
                None if pd.isna(row.get("best_iou")) else float(row["best_iou"]),
                None if pd.isna(row.get("topmost_iou")) else float(row["topmost_iou"]),
                pick_marker(frame, poses, "best"),
                pick_marker(frame, poses, "topmost"),
            )
        )
    return panels


FIGURES = (
    (
        "metrics.png",
        "Mean IoU, precision, recall, F1 and pickable rate per configuration, {confidence} bootstrap "
        "intervals over frames.",
    ),
    (
        "overlays.png",
        "Best mask of {overlay} against the topmost mask, each with its pick point and approach arrow, "
        "ground-truth objects outlined (thesis figures 18-21).",
    ),
    (
        "ranked_candidates.png",
        "The top candidates of one frame under {ranked}, each term's weighted contribution (thesis figures 14-15).",
    ),
    (
        "border_distance.png",
        "Distance of the chosen best masks to the image border per configuration (thesis figure 16).",
    ),
    (
        "tuned_worst.png",
        "The cross-validated `tuned` masks that are not pickable, then those of lowest F1, against the topmost mask.",
    ),
)


TUNING_METRICS = {"f1": "best_f1", "pickable_rate": "best_pickable"}  # tuning_table's metrics: per_frame.csv column


def tuning_table(results: dict[str, ConfigurationResult], baseline: str, n_resamples: int, seed: int) -> pd.DataFrame:
    """Each configuration's best-mask F1 and pickable rate (`TUNING_METRICS`) with intervals, and
    the difference to configuration `baseline` on the same frames (`<metric>_diff`), with a paired
    bootstrap interval: the frames are resampled together, so the interval is that of the
    mean per-frame difference. A configuration without results is a row marked `missing`."""
    rows = []
    reference = results[baseline].per_frame
    for name, result in results.items():
        if result.per_frame is None or reference is None:
            rows.append({"configuration": name, "missing": True})
            continue
        row: dict = {"configuration": name, "missing": False}
        paired = result.per_frame.merge(reference, on="frame_id", suffixes=("", "_base"), validate="one_to_one")
        for m, column in TUNING_METRICS.items():
            values = paired[column].to_numpy(np.float64)
            row[m], row[f"{m}_low"], row[f"{m}_high"] = bootstrap_mean(values, n_resamples, seed)
            difference = values - paired[f"{column}_base"].to_numpy(np.float64)
            row[f"{m}_diff"], row[f"{m}_diff_low"], row[f"{m}_diff_high"] = bootstrap_mean(
                difference, n_resamples, seed
            )
        row["frames_evaluated"] = int(paired["best_f1"].notna().sum())
        rows.append(row)
    metrics = [*TUNING_METRICS, *(f"{m}_diff" for m in TUNING_METRICS)]
    columns = [
        "configuration",
        *(f"{m}{s}" for m in metrics for s in ("", "_low", "_high")),
        "frames_evaluated",
        "missing",
    ]
    return pd.DataFrame(rows).reindex(columns=columns)


BIN_CLEARING_COLUMNS = [
    "configuration",
    "episodes",
    "objects",
    "cleared",
    "cleared_share",
    "attempts",
    "attempts_per_object",
    "main_failure",
]


def bin_clearing_table(summaries: dict[str, dict | None]) -> pd.DataFrame:
    """One row per configuration of its bin-clearing episodes (`episode_metrics.json`,
    binpick/trial/episodes.py; None: missing): BIN_CLEARING_COLUMNS, `main_failure` the most
    frequent failed outcome, then every outcome's count and every way an episode ended. A summary
    of episodes the stage did not run (`{"not_run": why}`) gives a row saying why."""
    rows = []
    for name, summary in summaries.items():
        if summary is None or "not_run" in summary:
            rows.append(
                {"configuration": name, "main_failure": f"not run: {summary['not_run']}" if summary else "missing"}
            )
            continue
        failures = {k: n for k, n in summary["outcomes"].items() if k != "success" and n}
        rows.append(
            {
                "configuration": name,
                **{k: summary[k] for k in BIN_CLEARING_COLUMNS[1:-1]},
                "main_failure": max(failures, key=failures.get) if failures else "none",
                **summary["outcomes"],
                **{f"ended_{k}": n for k, n in summary["ends"].items()},
            }
        )
    return pd.DataFrame(rows).reindex(
        columns=list(dict.fromkeys([*BIN_CLEARING_COLUMNS, *(k for r in rows for k in r)]))
    )


def prefilter_label(filter_cfg: FilterConfig) -> str:
    """The pre-filter in words, as the tables label it: 'pre-filter: predicted_iou > 0.8, stability_score > 0.9'."""
    parts = [
        f"{name} > {value:g}"
        for name, value in (
            ("predicted_iou", filter_cfg.predicted_iou_above),
            ("stability_score", filter_cfg.stability_score_above),
        )
        if value is not None
    ]
    return f"pre-filter: {', '.join(parts) if parts else 'none'}"


def proposer_text(proposals: ProposalsConfig) -> str:
    """The proposer in words, for the comparison with the thesis (which ran SAM ViT-B)."""
    if proposals.backend == "geometric":
        return "the project's weight-free geometric RGB-D proposer (`geometric`, not SAM)"
    if proposals.backend == "sam2":
        return f"SAM 2 {Path(proposals.model_cfg).stem} (`sam2`)"
    return f"SAM {proposals.model_type} (`{proposals.backend}`)"


def thesis_sections(
    out: Path,
    table2_frame: str | None,
    without_prefilter: list[str],
    prefilter: str,
    proposals: ProposalsConfig,
    n_frames: int,
) -> list[str]:
    """The page's sections for thesis Tables 2-5 and the comparison with the thesis's numbers
    (the tables' Markdown files in `out`)."""
    unfiltered = ", ".join(f"`{name}`" for name in without_prefilter)
    return [
        f"## Table 2: proposal quality per object of frame `{table2_frame}`",
        "",
        "Per ground-truth object of one frame (`report.table2_frame`), the best proposal's IoU, precision, recall "
        "and F1, and their mean.",
        "",
        (out / TABLES / "table2.md").read_text(),
        "",
        "## Table 3: without the pre-filter",
        "",
        f"Configuration(s) {unfiltered} scored again with every proposal a candidate (`without_prefilter`), "
        "and the topmost mask among all proposals.",
        "",
        (out / TABLES / "table3.md").read_text(),
        "",
        "## Table 4: the topmost mask per frame",
        "",
        "The topmost mask (lowest median depth) among all proposals, on frames spread over the dataset "
        "(`report.table4_frames`), and their mean.",
        "",
        (out / TABLES / "table4.md").read_text(),
        "",
        "## Table 5: what the pre-filter does",
        "",
        f"Candidates per frame and the chosen masks' metrics with every proposal a candidate and after the "
        f"{prefilter}. The proposer's own non-maximum suppression runs before the cache, so the counts are after "
        "it (the cache does not keep the masks it suppressed).",
        "",
        (out / TABLES / "table5.md").read_text(),
        "",
        "## Comparison with the thesis's published numbers",
        "",
        "The thesis's rows of Tables 1, 3 and 11 (`binpick/report/thesis_numbers.csv`, its source in the file's "
        "header) beside this run's row of the same table. They are not the same experiment: the thesis ran SAM "
        f"ViT-B on the synthetic Siléane bricks, 30 frames (Table 1 on the first 10); this run used "
        f"{proposer_text(proposals)} on this dataset, {n_frames} frames (Table 1 on all of them). The thesis's "
        f"weights of its Table 3 attempt are not restated, so its row is compared with {unfiltered} without the "
        "pre-filter. Table 5's numbers are not restated in the project's source for the thesis, so it "
        "has no row here.",
        "",
        (out / TABLES / "thesis_comparison.md").read_text(),
        "",
    ]


def bin_clearing_section(out: Path, overlay: str, episodes: EpisodesConfig) -> list[str]:
    """The page's section on the before/after-lift figure and the bin-clearing episodes."""
    return [
        "## Pick trials before and after the lift",
        "",
        f"The trials of `{overlay}`'s best and topmost picks on a few frames (`trial.figure_frames`), seen from the "
        "side: the object the mask matched green, another object the cup held red.",
        "",
        f"![trial_lifts/{overlay}.png](trial_lifts/{overlay}.png)",
        "",
        "## Bin-clearing episodes",
        "",
        f"Scenes 0-{episodes.scenes - 1} of the synthetic generator, each cleared once per configuration: render, "
        "propose, score, try the ranked candidates until one holds a body, remove what was lifted, let the rest "
        f"settle, render again; at most {episodes.attempts_per_object:g} attempts per brick. `cleared_share`: lifted "
        "bricks over bricks; `attempts_per_object`: attempts over lifted bricks; then the count of each attempt's "
        "outcome and of each way an episode ended (binpick/trial/episodes.py). Point values over "
        f"{episodes.scenes} scenes, no intervals.",
        "",
        (out / TABLES / "bin_clearing.md").read_text(),
        "",
    ]


def tuning_section(out: Path, baseline: str, tune: dict) -> list[str]:
    """The page's section on the terms beyond the thesis and the tuned weights (`tune`: folds.json,
    which says why when the tune stage could not tune)."""
    if "skipped" in tune:
        return [
            "## Beyond the thesis: occlusion and separation terms, tuned weights",
            "",
            f"Each configuration's best mask and the difference to `{baseline}` on the same frames (paired "
            f"bootstrap). No `tuned` rows: the tune stage did not tune, {tune['skipped']}.",
            "",
            (out / TABLES / "tuning.md").read_text(),
            "",
        ]
    settings = tune["tune"]
    return [
        "## Beyond the thesis: occlusion and separation terms, tuned weights",
        "",
        "Each configuration's best mask beside the tune stage's `tuned` weights, and the difference to "
        f"`{baseline}` on the same frames with a paired bootstrap interval (frames resampled together). `tuned` is "
        f"never in-sample: the scenes are dealt into {settings['folds']} folds and each fold's masks are chosen "
        f"with weights tuned on the other folds ({settings['trials_per_fold']} TPE trials, objective "
        f"{1 - settings['pickable_share']:g} x F1 + {settings['pickable_share']:g} x pickable rate on the training "
        "frames; `folds.json` in the results holds each fold's weights). "
        "`final_occlusion_separation` adds the occlusion and separation terms (binpick/scoring/surroundings.py) "
        "to `final`, hand-set on other data.",
        "",
        (out / TABLES / "tuning.md").read_text(),
        "",
    ]


def table11_intro() -> str:
    """What report_page says of Table 11's columns, with the thresholds the code uses now."""
    return (
        f"Means over the evaluated frames with {percent_text(CONFIDENCE)} bootstrap intervals over frames "
        "(`undefined` where no frame could be evaluated). `pickable_rate`: share of frames whose chosen mask "
        f"is an object at least {percent_text(PICKABLE_VISIBLE_FRACTION)} visible (IoU >= {PICKABLE_MIN_IOU:g} "
        "with it); frames whose ground truth gives no visible fractions are left out of it and counted in "
        "`frames_pickability_unknown`. The pick pose of each chosen mask (the `trial` stage): "
        "`contact_on_object`, the share of frames whose contact point lies on the object the mask matched "
        "(frames whose mask matched one); `surface_distance_mm` and `normal_error_deg`, the medians of the "
        "contact point's distance to that object's posed mesh and of the angle between the estimated normal "
        "and the mesh's (undefined without meshes and poses); `frames_no_pose`, chosen masks without a pose. "
        "The physics trial of each pick (the `trial` stages, pybullet): `pick_success`, the share of frames "
        "whose pick lifted and held the matched object without dragging others; `wrong_object`, the share "
        "that lifted another object; `disturbance_mm`, the median largest displacement of the other objects "
        "when the cup held a body. The oracle row picks, per frame, the most visible ground-truth object "
        "(the topmost among equals) at its own pick pose: the ceiling of any mask choice."
    )


def report_page(
    dataset: str,
    backend: str,
    out: Path,
    missing: list[str],
    border: pd.DataFrame,
    overlay: str,
    ranked: str,
    thesis_tables: list[str],
    episodes: EpisodesConfig,
) -> str:
    """`reports/<dataset>/README.md`: the tables and the figures on one page."""
    lines = [
        f"# Results: dataset `{dataset}`, proposer `{backend}`",
        "",
        "Generated by the `report` stage (`dvc repro`); every number comes from this run.",
        "",
    ]
    if missing:
        lines += [
            f"**Missing results** for configuration(s) {', '.join(f'`{m}`' for m in missing)}: "
            "their rows are marked `missing`; run their score stages.",
            "",
        ]
    lines += [
        "## Table 11: best mask per weight configuration, and the topmost mask",
        "",
        table11_intro(),
        "",
        (out / TABLES / "table11.md").read_text(),
        "",
        "## Table 1: proposal quality",
        "",
        "Per ground-truth object, the best IoU any proposal reaches (and that proposal's precision, "
        "recall, F1), averaged over objects; intervals from resampling frames.",
        "",
        (out / TABLES / "table1.md").read_text(),
        "",
        *thesis_tables,
        *bin_clearing_section(out, overlay, episodes),
        "## Distance of the chosen mask to the image border",
        "",
        f"Frames whose chosen best mask lies within {BORDER_TOUCH_PX:g} px of the image border, and the median "
        "distance:",
        "",
        border.to_markdown(index=False, floatfmt=".3f") if len(border) else "(no results)",
        "",
        "## Figures",
        "",
    ]
    captions = {"overlay": f"`{overlay}`", "ranked": f"`{ranked}`", "confidence": percent_text(CONFIDENCE)}
    for name, caption in FIGURES:
        if (out / "figures" / name).is_file():
            lines += [caption.format(**captions), "", f"![{name}](figures/{name})", ""]
    lines += [
        f"Tables as CSV and LaTeX in `{TABLES}/` beside this page: `table<N>.csv`, `table<N>.tex` for N = 1-5 and 11; "
        "the comparison as `thesis_comparison.csv`; per frame and configuration: `per_frame.csv`.",
        "",
    ]
    return "\n".join(lines)


CELL_SHIFT_METRICS = ("best_f1", "best_pickable", "success")  # of the cell-shift table, with intervals
CELL_SHIFT_SHOWN = ("final", "final_metric_area", "tuned")  # the page's columns (the CSV holds every configuration)
HOME_SETTING = "home"  # the cell-shift setting that changes nothing (conf/cell_shift/default.yaml): the reference
SHIFT_F1_MARGIN = 0.03  # the benchmark's goal: on every shifted setting F1 within this of the configuration's home F1
SHIFT_PICKABLE_GOAL = 0.95  # ... and a pickable rate of at least this


def cell_shift_table(frames: pd.DataFrame, n_resamples: int, seed: int) -> pd.DataFrame:
    """One row per setting and configuration of the cell-shift benchmark's frames
    (binpick/shift/cells.py FRAME_COLUMNS), in their order: `frames`, `proposals_per_frame`, the
    proposals' mean best IoU (`proposal_best_iou`, objects at least half visible) and for each
    of CELL_SHIFT_METRICS its mean with a bootstrap interval (`_low`, `_high`)."""
    rows = []
    for (setting, configuration), group in frames.groupby(["setting", "configuration"], sort=False):
        row = {
            "setting": setting,
            "configuration": configuration,
            "frames": len(group),
            "proposals_per_frame": float(group["proposals"].mean()),
            "proposal_best_iou": float(group["proposal_best_iou"].mean()),
        }
        for m in CELL_SHIFT_METRICS:
            row[m], row[f"{m}_low"], row[f"{m}_high"] = bootstrap_mean(group[m].to_numpy(), n_resamples, seed)
        rows.append(row)
    return pd.DataFrame(rows)


def cell_shift_summary(
    frames: pd.DataFrame, table: pd.DataFrame, baseline: str, n_resamples: int, seed: int
) -> pd.DataFrame:
    """One row per configuration of the cell-shift benchmark's frames (binpick/shift/cells.py
    FRAME_COLUMNS) over every shifted setting together (all but HOME_SETTING): `frames`, the
    means of CELL_SHIFT_METRICS with bootstrap intervals over those frames, the mean per-frame
    difference of `best_f1` to configuration `baseline` on the same frames (`best_f1_diff`, a
    paired bootstrap interval: the frames are resampled together), and of `settings` shifted
    ones how many keep the benchmark's goals in `table` (`cell_shift_table`'s rows):
    `f1_within_margin` (mean F1 at least the configuration's home F1 less SHIFT_F1_MARGIN; NaN
    without a home setting) and `pickable_at_goal` (mean pickable rate at least SHIFT_PICKABLE_GOAL)."""
    shifted = frames[frames["setting"] != HOME_SETTING]
    reference = shifted[shifted["configuration"] == baseline][["setting", "frame_id", "best_f1"]]
    per_setting = table.set_index(["setting", "configuration"])
    rows = []
    for configuration, group in shifted.groupby("configuration", sort=False):
        row: dict = {"configuration": configuration, "frames": len(group)}
        for m in CELL_SHIFT_METRICS:
            row[m], row[f"{m}_low"], row[f"{m}_high"] = bootstrap_mean(group[m].to_numpy(), n_resamples, seed)
        paired = group.merge(reference, on=["setting", "frame_id"], suffixes=("", "_base"), validate="one_to_one")
        difference = (paired["best_f1"] - paired["best_f1_base"]).to_numpy(np.float64)
        row["best_f1_diff"], row["best_f1_diff_low"], row["best_f1_diff_high"] = bootstrap_mean(
            difference, n_resamples, seed
        )
        settings = per_setting.xs(configuration, level="configuration").drop(index=HOME_SETTING, errors="ignore")
        home = per_setting["best_f1"].get((HOME_SETTING, configuration), math.nan)
        row["settings"] = len(settings)
        row["f1_within_margin"] = (
            int((settings["best_f1"] >= home - SHIFT_F1_MARGIN).sum()) if math.isfinite(home) else math.nan
        )
        row["pickable_at_goal"] = int((settings["best_pickable"] >= SHIFT_PICKABLE_GOAL).sum())
        rows.append(row)
    return pd.DataFrame(rows)


def cell_shift_summary_display(summary: pd.DataFrame, baseline: str) -> pd.DataFrame:
    """The page's form of `cell_shift_summary`: 'mean [low, high]' per metric and the counts of
    shifted settings that keep each goal, as 'k of n'."""
    out = []
    for _, r in summary.iterrows():
        within = "-" if pd.isna(r["f1_within_margin"]) else f"{int(r['f1_within_margin'])} of {r['settings']}"
        out.append(
            {
                "configuration": r["configuration"],
                "frames": r["frames"],
                "F1": format_interval(r["best_f1"], r["best_f1_low"], r["best_f1_high"]),
                f"F1 - {baseline}, paired": format_interval(
                    r["best_f1_diff"], r["best_f1_diff_low"], r["best_f1_diff_high"]
                ),
                "pickable": format_interval(r["best_pickable"], r["best_pickable_low"], r["best_pickable_high"]),
                "success": format_interval(r["success"], r["success_low"], r["success_high"]),
                f"settings with F1 within {SHIFT_F1_MARGIN:g} of home": within,
                f"settings with pickable >= {SHIFT_PICKABLE_GOAL:g}": f"{r['pickable_at_goal']} of {r['settings']}",
            }
        )
    return pd.DataFrame(out)


def cell_shift_display(table: pd.DataFrame, shown: tuple[str, ...]) -> pd.DataFrame:
    """The page's form of `cell_shift_table`: one row per setting, 'mean [low, high]' of F1 and
    pick success for each configuration of `shown` present, and the proposals per frame."""
    out = []
    for setting, group in table.groupby("setting", sort=False):
        row = {
            "setting": setting,
            "proposals/frame": round(float(group["proposals_per_frame"].iloc[0])),
            "proposals' best IoU": round(float(group["proposal_best_iou"].iloc[0]), 3),
        }
        for _, r in group[group["configuration"].isin(shown)].iterrows():
            for m, label in (("best_f1", "F1"), ("best_pickable", "pickable"), ("success", "success")):
                row[f"{r['configuration']} {label}"] = format_interval(r[m], r[f"{m}_low"], r[f"{m}_high"])
        out.append(row)
    return pd.DataFrame(out)


def cell_shift_section(
    out: Path, scenes: int, shown: tuple[str, ...], confidence: float, baseline: str, missing: bool
) -> list[str]:
    """The page's section on the cell-shift benchmark (`tables/cell_shift.md`, `figures/cell_shift.png`,
    `tables/cell_shift_summary.md`, its F1 differences to configuration `baseline`); with
    `missing` (the score stage's cell-shift rows are not there) it says so."""
    title = "## Cell shift: the pick in cells it was never tuned for"
    if missing:
        return [
            title,
            "",
            "**Missing**: the cell shift's rows, which the `score` stage writes (`dvc repro score`).",
            "",
        ]
    return [
        title,
        "",
        f"The generator with one factor changed at a time, or a few together, {scenes} scenes per setting drawn "
        "with the benchmark's own seed (conf/cell_shift/default.yaml; binpick/shift/cells.py): camera height, "
        "focal length, resolution, part size and holes, bin, colour and light, clutter, and the depth sensor "
        "(a Kinect-like projector shadow; RealSense-like dropout on dark, shiny and oblique surfaces, 30-70 % of "
        "the pixels). Mean F1, pickable rate and physics pick success of the best mask with "
        f"{percent_text(confidence)} bootstrap intervals over the frames, for "
        f"{', '.join(f'`{s}`' for s in shown)}, with the benchmark's own pre-filter and area mode (the thesis's, "
        "`cell_shift.filter` and `cell_shift.area`, whatever the pipeline's); `tuned` is tuned on the "
        "default data only (the home setting's generator), never on a setting. Every configuration: "
        "`tables/cell_shift.csv`.",
        "",
        (out / TABLES / "cell_shift.md").read_text(),
        "",
        "![figures/cell_shift.png](figures/cell_shift.png)",
        "",
        "Over every shifted setting together (home left out), each configuration's means with intervals over the "
        f"frames, its F1's difference to `{baseline}` on the same frames (a paired interval), and how many "
        f"shifted settings keep the benchmark's goals: a mean F1 within {SHIFT_F1_MARGIN:g} of the "
        f"configuration's own home F1, and a pickable rate of at least {SHIFT_PICKABLE_GOAL:g}.",
        "",
        (out / TABLES / "cell_shift_summary.md").read_text(),  # ends in a newline: the blank line after it
    ]
