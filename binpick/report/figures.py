"""The report's figures, as pure functions that return matplotlib Figures.

Every function takes plain data (a DataFrame, arrays, a list of panels) and returns a
`matplotlib.figure.Figure`; none reads or writes a file, so the report stage decides where
the PNGs go. The figures are meant to survive greyscale printing: every series has a
colour from the Okabe-Ito colour-blind-safe palette *and* a hatch, line style or marker of
its own.

- `metrics_figure`: thesis Table 11 as grouped bars with bootstrap intervals.
- `overlay_montage`: thesis figures 18-21, best and topmost mask over the RGB image.
- `ranked_candidates_figure`: thesis figures 14-15, why the top candidates of one frame
  rank as they do (each term's weighted contribution).
- `border_distance_figure` / `border_distance_summary`: thesis figure 16 (the border term
  moves picks to the bin centre) as a distribution and as numbers.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.patheffects as path_effects
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, PathPatch
from matplotlib.path import Path as MplPath

from binpick.core.figures import note_figure
from binpick.scoring.features import mask_outlines
from binpick.scoring.scorer import SUMMARY_METRICS, WEIGHT_NAMES

# Okabe-Ito, the colour-blind-safe palette (black left out: it is used for text and outlines).
OKABE_ITO = {
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "bluish_green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish_purple": "#CC79A7",
}

METRIC_LABELS = {
    "iou": "IoU",
    "precision": "precision",
    "recall": "recall",
    "f1": "F1",
    "pickable_rate": "pickable rate",
}
METRIC_STYLE = {  # colour, hatch; keys: binpick.scoring.scorer.SUMMARY_METRICS
    "iou": (OKABE_ITO["blue"], ""),
    "precision": (OKABE_ITO["orange"], "///"),
    "recall": (OKABE_ITO["bluish_green"], "\\\\\\"),
    "f1": (OKABE_ITO["vermillion"], "xxx"),
    "pickable_rate": (OKABE_ITO["reddish_purple"], "..."),
}

TERM_LABELS = {  # keys: binpick.scoring.scorer.WEIGHT_NAMES
    "depth": "depth (relative to the nearest candidate)",
    "var": "depth spread (standard deviation)",
    "area": "area",
    "shape": "shape (compactness)",
    "border": "border",
    "sam_iou": "SAM predicted IoU",
    "sam_stability": "SAM stability",
    "occlusion": "occlusion (outline under something nearer)",
    "separation": "separation (no depth step around)",
    "metric_area": "area in square metres (against the frame's typical object)",
}
TERM_STYLE = {  # colour, hatch
    "depth": (OKABE_ITO["blue"], ""),
    "var": (OKABE_ITO["sky_blue"], "///"),
    "area": (OKABE_ITO["orange"], "\\\\\\"),
    "shape": (OKABE_ITO["bluish_green"], "xxx"),
    "border": (OKABE_ITO["vermillion"], "..."),
    "sam_iou": (OKABE_ITO["yellow"], "---"),
    "sam_stability": (OKABE_ITO["reddish_purple"], "ooo"),
    "occlusion": (OKABE_ITO["blue"], "+++"),  # the terms beyond the thesis reuse colours, told apart by hatch
    "separation": (OKABE_ITO["orange"], "**"),
    "metric_area": (OKABE_ITO["bluish_green"], "||"),
}

BEST_COLOUR = OKABE_ITO["sky_blue"]
TOPMOST_COLOUR = OKABE_ITO["orange"]

# A chosen mask within this many pixels of the image border "touches" the border.
BORDER_TOUCH_PX = 5.0

# gid of the artists the tests (and anyone inspecting a figure) can count.
METRIC_BAR_GID = "metric-bar"
TERM_BAR_GID = "term-bar"


def _finite(x: object) -> bool:
    """True for a real finite number (None, NaN and non-numbers are not)."""
    try:
        return x is not None and bool(np.isfinite(float(x)))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return False


def _fmt(x: object, spec: str = ".2f") -> str:
    return format(float(x), spec) if _finite(x) else "n/a"  # type: ignore[arg-type]


def percent_text(fraction: float) -> str:
    """A fraction as the report writes a percentage: 0.95 -> '95 %', 0.025 -> '2.5 %'."""
    return f"{round(fraction * 100, 6):g} %"


# --------------------------------------------------------------------------------------
# 1. metrics per configuration
# --------------------------------------------------------------------------------------


def _numeric_column(table: pd.DataFrame, name: str) -> np.ndarray:
    """(len(table),) float64 of a column; all NaN when the column is absent."""
    if name not in table.columns:
        return np.full(len(table), np.nan)
    return pd.to_numeric(table[name], errors="coerce").to_numpy(dtype=np.float64)


def _draw_metric_bars(ax: plt.Axes, table: pd.DataFrame, missing: np.ndarray, group: float) -> None:
    """One bar per defined metric of each configuration (row `i` centred on y = i), with its
    interval as an error bar and its value written beside it; "undefined" in place of a NaN."""
    h = group / len(SUMMARY_METRICS)
    for j, metric in enumerate(SUMMARY_METRICS):
        colour, hatch = METRIC_STYLE[metric]
        value, low, high = (_numeric_column(table, f"{metric}{s}") for s in ("", "_low", "_high"))
        y = np.arange(len(table)) - group / 2 + h * (j + 0.5)
        defined = np.isfinite(value) & ~missing
        bars = ax.barh(
            y[defined],
            value[defined],
            height=h * 0.92,
            color=colour,
            hatch=hatch,
            edgecolor="black",
            linewidth=0.6,
            label=METRIC_LABELS[metric],
        )
        for bar in bars:
            bar.set_gid(METRIC_BAR_GID)
        with_ci = defined & np.isfinite(low) & np.isfinite(high)
        if with_ci.any():
            v = value[with_ci]
            xerr = np.vstack([np.clip(v - low[with_ci], 0, None), np.clip(high[with_ci] - v, 0, None)])
            ax.errorbar(v, y[with_ci], xerr=xerr, fmt="none", ecolor="black", elinewidth=1.0, capsize=2.5)
        for k in np.nonzero(defined)[0]:
            right = max(value[k], high[k]) if np.isfinite(high[k]) else value[k]
            ax.text(right + 0.012, y[k], f"{value[k]:.2f}", va="center", ha="left", fontsize=7)
        for k in np.nonzero(~np.isfinite(value) & ~missing)[0]:
            ax.text(
                0.01,
                y[k],
                f"{METRIC_LABELS[metric]}: undefined",
                va="center",
                ha="left",
                fontsize=7,
                style="italic",
                color="0.25",
            )


def _metrics_legend(fig: Figure, ax: plt.Axes, confidence: float) -> None:
    """The figure's legend: the metrics' encodings (also when no bar is drawn) and the interval."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:  # nothing defined at all: still explain the encoding
        handles = [
            Patch(facecolor=METRIC_STYLE[m][0], hatch=METRIC_STYLE[m][1], edgecolor="black") for m in SUMMARY_METRICS
        ]
        labels = [METRIC_LABELS[m] for m in SUMMARY_METRICS]
    handles.append(Line2D([], [], color="black", marker="|", markersize=8, linewidth=1.0))
    labels.append(f"{percent_text(confidence)} bootstrap CI")
    fig.legend(
        handles,
        labels,
        loc="lower center",
        ncol=len(labels),
        fontsize=8.5,
        frameon=False,
        handlelength=2.2,
        handleheight=1.2,
    )


def metrics_figure(table: pd.DataFrame, confidence: float) -> Figure:
    """Grouped horizontal bars of the mean metrics per configuration, with bootstrap CIs.

    `table`: one row per configuration, in display order (top to bottom), with columns
    `configuration` (str), for every metric m in `SUMMARY_METRICS` (iou, precision, recall,
    f1, pickable_rate) the mean `m` and the interval bounds `m_low`, `m_high` (floats in
    [0, 1], NaN when undefined), and `missing` (bool, the configuration's results file
    was missing; optional, False when absent). A metric column that is absent counts as
    undefined. `confidence`: the intervals' level (0.95 for 95 %), for the legend.

    A NaN metric draws no bar but the word "undefined" in its place (never a zero bar);
    a missing configuration draws an empty group labelled "missing". NaN interval bounds
    draw the bar without an error bar. Each bar carries `gid == METRIC_BAR_GID`.
    """
    if "configuration" not in table.columns:
        raise ValueError("metrics table needs a 'configuration' column")
    n_conf, group = len(table), 0.82
    fig, ax = plt.subplots(figsize=(9.5, 1.4 + 0.95 * max(n_conf, 1)))
    missing = (
        table["missing"].fillna(False).astype(bool).to_numpy()
        if "missing" in table.columns
        else np.zeros(n_conf, dtype=bool)
    )
    if n_conf == 0:
        ax.text(0.5, 0.5, "no configuration to show", ha="center", va="center", transform=ax.transAxes)
    _draw_metric_bars(ax, table, missing, group)
    for i in np.nonzero(missing)[0]:
        ax.axhspan(i - group / 2, i + group / 2, facecolor="0.93", edgecolor="0.5", hatch="", linestyle=":", zorder=0)
        ax.text(0.5, i, "missing (no results file)", ha="center", va="center", fontsize=10, style="italic", color="0.2")
    ax.set_yticks(np.arange(n_conf))
    ax.set_yticklabels([str(c) for c in table["configuration"]])
    ax.set_ylim(max(n_conf, 1) - 0.5, -0.5)  # first configuration on top
    ax.set_xlim(0, 1.12)
    ax.set_xticks(np.linspace(0, 1, 6))
    ax.set_xlabel("mean over frames (dimensionless, 0-1; pickable rate = share of frames)")
    ax.set_ylabel("weight configuration")
    ax.grid(axis="x", color="0.85", linewidth=0.6)
    ax.set_axisbelow(True)
    _metrics_legend(fig, ax, confidence)
    ax.set_title(f"Mean metrics of the chosen mask per configuration ({percent_text(confidence)} bootstrap CIs)")
    fig.tight_layout(rect=(0, 0.4 / fig.get_figheight(), 1, 1))
    return fig


# --------------------------------------------------------------------------------------
# 2. overlay montage
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class OverlayPanel:
    """One frame of `overlay_montage`.

    `rgb` (H, W, 3) uint8; `best`, `topmost` (H, W) bool masks or None (no candidate);
    `ground_truth` a list of (H, W) bool instance masks; `best_iou`, `topmost_iou` the IoU
    of each against its matched instance, None (or NaN) when unknown; `best_pick`,
    `topmost_pick` the pick point of each as ((u, v) contact, (u, v) start of the approach
    arrow), pixels, None without a pose.
    """

    frame_id: str
    rgb: np.ndarray
    best: np.ndarray | None
    topmost: np.ndarray | None
    ground_truth: list[np.ndarray]
    best_iou: float | None
    topmost_iou: float | None
    best_pick: tuple[tuple[float, float], tuple[float, float]] | None = None
    topmost_pick: tuple[tuple[float, float], tuple[float, float]] | None = None


def _signed_area(pts: np.ndarray) -> float:
    """Shoelace area of a closed polygon (N, 2); the sign gives its orientation."""
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def mask_path(mask: np.ndarray) -> MplPath | None:
    """A compound matplotlib path of a (H, W) bool mask's outlines (holes included), in pixels.

    The outlines are `binpick.scoring.features.mask_outlines` (those of the shape score).
    Vertices are (x, y) pixel centres, the image convention of `imshow`. None for an empty mask.
    """
    m = np.ascontiguousarray(np.asarray(mask, dtype=bool), dtype=np.uint8)
    if not m.any():
        return None
    vertices, codes = [], []
    for points, depth in mask_outlines(m):
        pts = points.astype(np.float64)
        if len(pts) == 1:  # a single pixel: draw a tiny square around it
            x, y = pts[0]
            pts = np.array([[x - 0.5, y - 0.5], [x + 0.5, y - 0.5], [x + 0.5, y + 0.5], [x - 0.5, y + 0.5]])
        # Outer outlines (and islands in holes) one way round, holes the other, so that the
        # renderer's non-zero winding rule leaves the holes empty (hatches included).
        if (_signed_area(pts) > 0) != (depth % 2 == 1):
            pts = pts[::-1]
        vertices.append(np.vstack([pts, pts[:1]]))
        codes.append([MplPath.MOVETO] + [MplPath.LINETO] * (len(pts) - 1) + [MplPath.CLOSEPOLY])
    return MplPath(np.vstack(vertices), np.concatenate(codes))


def _overlay_legend_handles() -> tuple[list, list[str]]:
    best = Patch(facecolor=(*matplotlib.colors.to_rgb(BEST_COLOUR), 0.4), edgecolor=BEST_COLOUR, linewidth=2.5)
    top = Patch(facecolor="none", edgecolor=TOPMOST_COLOUR, hatch="///", linewidth=2.0, linestyle="--")
    gt = Line2D(
        [],
        [],
        color="white",
        linewidth=1.0,
        path_effects=[path_effects.Stroke(linewidth=2.2, foreground="black"), path_effects.Normal()],
    )
    picks = [
        Line2D(
            [],
            [],
            color=colour,
            marker=marker,
            markersize=8,
            markerfacecolor="white",
            markeredgecolor="black",
            linewidth=2.0,
            linestyle=style,
        )
        for colour, marker, style in ((BEST_COLOUR, "o", "-"), (TOPMOST_COLOUR, "s", "--"))
    ]
    return [best, top, gt, *picks], [
        "best mask (filled, solid outline)",
        "topmost mask (hatched, dashed outline)",
        "ground-truth objects (thin outline)",
        "best mask's pick point and approach",
        "topmost mask's pick point and approach",
    ]


def _draw_pick(
    ax: plt.Axes, pick: tuple[tuple[float, float], tuple[float, float]], colour: str, marker: str, style: str
) -> None:
    """The approach arrow (from its start onto the contact point) and the contact marker."""
    (u, v), (u0, v0) = pick
    ax.annotate(
        "",
        xy=(u, v),
        xytext=(u0, v0),
        zorder=7,
        arrowprops=dict(
            arrowstyle="-|>",
            color=colour,
            linewidth=2.0,
            linestyle=style,
            shrinkA=0,
            shrinkB=4,
            path_effects=[path_effects.Stroke(linewidth=3.5, foreground="black"), path_effects.Normal()],
        ),
    )
    ax.plot([u], [v], marker=marker, markersize=8, markerfacecolor="white", markeredgecolor="black", zorder=8)


def _panel_note(panel: OverlayPanel) -> str:
    """What a panel lacks ("no candidate", "no best mask", ...), '' when it has both masks."""
    if panel.best is None and panel.topmost is None:
        return "no candidate"
    return "\n".join(
        note
        for note, lacking in (("no best mask", panel.best is None), ("no topmost mask", panel.topmost is None))
        if lacking
    )


def _draw_overlay_panel(ax: plt.Axes, panel: OverlayPanel) -> None:
    """One frame of the montage: dimmed RGB, ground-truth outlines, best mask, topmost mask, note, title."""
    gt_effects = [path_effects.Stroke(linewidth=2.0, foreground="black"), path_effects.Normal()]
    rgb = np.asarray(panel.rgb)
    ax.imshow((rgb.astype(np.float32) * 0.5).astype(np.uint8), interpolation="nearest")
    for gt in panel.ground_truth:
        path = mask_path(gt)
        if path is not None:
            ax.add_artist(
                PathPatch(path, facecolor="none", edgecolor="white", linewidth=0.9, path_effects=gt_effects, zorder=3)
            )  # add_artist: the image sets the limits, no per-vertex update
    if panel.best is not None and panel.best.any():
        fill = np.zeros((*panel.best.shape, 4), dtype=np.float32)
        fill[panel.best] = (*matplotlib.colors.to_rgb(BEST_COLOUR), 0.42)
        ax.imshow(fill, interpolation="nearest", zorder=2)
        ax.add_artist(
            PathPatch(mask_path(panel.best), facecolor="none", edgecolor=BEST_COLOUR, linewidth=2.8, zorder=4)
        )
    if panel.topmost is not None and panel.topmost.any():
        ax.add_artist(
            PathPatch(
                mask_path(panel.topmost),
                facecolor="none",
                edgecolor=TOPMOST_COLOUR,
                hatch="///",
                linewidth=2.0,
                linestyle=(0, (4, 3)),
                zorder=5,
            )
        )
    for pick, colour, marker, style in (
        (panel.best_pick, BEST_COLOUR, "o", "-"),
        (panel.topmost_pick, TOPMOST_COLOUR, "s", "--"),
    ):
        if pick is not None:
            _draw_pick(ax, pick, colour, marker, style)
    note = _panel_note(panel)
    if note:
        ax.text(
            0.5,
            0.5,
            note,
            ha="center",
            va="center",
            transform=ax.transAxes,
            fontsize=12,
            color="black",
            bbox=dict(boxstyle="round", facecolor="white", edgecolor="black", alpha=0.9),
            zorder=6,
        )
    ax.set_xlim(-0.5, rgb.shape[1] - 0.5)
    ax.set_ylim(rgb.shape[0] - 0.5, -0.5)
    same = panel.best is not None and panel.topmost is not None and np.array_equal(panel.best, panel.topmost)
    ax.set_title(
        f"{panel.frame_id}{' (best = topmost)' if same else ''}\n"
        f"best IoU {_fmt(panel.best_iou)} | topmost IoU {_fmt(panel.topmost_iou)}",
        fontsize=9.5,
    )


def overlay_montage(panels: Sequence[OverlayPanel], title: str, ncols: int = 3) -> Figure:
    """A grid of frames: dimmed RGB, best mask, topmost mask and ground-truth outlines.

    The best mask is filled (semi-transparent sky blue) with a thick solid outline; the
    topmost mask is hatched with a dashed orange outline drawn on top, so that when both
    are the same mask the dashes alternate with the solid outline. Ground-truth instances
    are thin white lines with a black edge. Each subplot title gives the frame id and both
    IoUs; a panel without a best/topmost mask says so. One legend for the figure.
    """
    n = len(panels)
    ncols = max(1, min(ncols, n)) if n else 1
    nrows = max(1, -(-n // ncols))
    aspect = panels[0].rgb.shape[0] / panels[0].rgb.shape[1] if n else 0.75
    fig, axes = plt.subplots(
        nrows, ncols, figsize=(4.3 * ncols, nrows * (4.1 * aspect + 0.55) + 0.8), squeeze=False, layout="constrained"
    )
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in axes.ravel()[n:]:
        ax.set_axis_off()
    if not n:
        axes[0, 0].set_axis_off()
        axes[0, 0].text(0.5, 0.5, "no frames to show", ha="center", va="center", transform=axes[0, 0].transAxes)
    for ax, panel in zip(axes.ravel(), panels):
        _draw_overlay_panel(ax, panel)
    handles, labels = _overlay_legend_handles()
    # One legend row across a wide grid; stacked entries when the grid is one or two frames wide.
    fig.legend(
        handles,
        labels,
        loc="outside lower center",
        ncol=3 if min(ncols, n) >= 3 else 1,
        fontsize=9,
        frameon=False,
        handlelength=2.6,
        handleheight=1.3,
    )
    fig.suptitle(title)
    return fig


# --------------------------------------------------------------------------------------
# 3. ranked candidates of one frame
# --------------------------------------------------------------------------------------


def _draw_term_segments(
    ax: plt.Axes, values: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, list, list[str], list[str]]:
    """Stacked segments of each term's (n,) weighted values at y = 0..n-1, positive ones to the
    right of zero, negative ones to the left. Returns the right and left ends of each bar, the
    legend's handles and labels, and the terms left out because they are zero everywhere."""
    n = len(values["depth"])
    pos, neg = np.zeros(n), np.zeros(n)
    handles, labels, zero = [], [], []
    for term in WEIGHT_NAMES:
        v = values[term]
        if not np.any(np.abs(v) > 1e-12):
            zero.append(term)
            continue
        colour, hatch = TERM_STYLE[term]
        left = np.where(v >= 0, pos, neg + v)
        bars = ax.barh(
            np.arange(n), np.abs(v), left=left, height=0.62, color=colour, hatch=hatch, edgecolor="black", linewidth=0.6
        )
        for bar, value in zip(bars, v):
            bar.set_gid(TERM_BAR_GID)
            if value == 0:  # a zero-width bar would still draw its edge as a line
                bar.set_visible(False)
        handles.append(Patch(facecolor=colour, hatch=hatch, edgecolor="black", linewidth=0.6))
        labels.append(TERM_LABELS[term])
        pos, neg = pos + np.clip(v, 0, None), neg + np.clip(v, None, 0)
    return pos, neg, handles, labels, zero


def ranked_candidates_figure(ranked: pd.DataFrame, configuration: str, frame_id: str | None) -> Figure:
    """Why the top-k candidates of one frame rank as they do: stacked bars of weighted terms.

    `ranked`: the table of `binpick.scoring.scorer.ranked_candidates`, one row per candidate
    with `rank` (1 = best), `mask_id`, the weighted terms `<term>_weighted` for every term of
    `WEIGHT_NAMES` (dimensionless penalties, weight * term), `score` (their sum) and `iou`
    (NaN when the frame has no ground truth). `frame_id` None: the dataset has no frame.

    One horizontal bar per candidate, rank 1 on top, labelled "#rank mask id, IoU x.xx".
    The depth term (30 * ~1 m) dwarfs the others, so its segment is drawn relative to the
    smallest depth term among the shown candidates; every other term is drawn as is
    (negative contributions to the left of zero). The full score is written at each bar's
    end. Terms that are zero for every shown candidate are left out of the legend and named
    in a note. Each segment carries `gid == TERM_BAR_GID`.
    """
    ranked = ranked.sort_values("rank", kind="stable").reset_index(drop=True)
    n = len(ranked)
    if frame_id is None:
        return note_figure("no frame in this dataset", f"Top candidates, configuration {configuration}")
    title = f"Top-{n} candidates of {frame_id}, configuration {configuration}"
    if n == 0:
        return note_figure("no candidate in this frame", title)
    fig, ax = plt.subplots(figsize=(11.5, 2.1 + 0.5 * max(n, 3)))
    values = {t: ranked[f"{t}_weighted"].to_numpy(dtype=np.float64) for t in WEIGHT_NAMES}
    depth_min = float(values["depth"].min())
    values["depth"] = values["depth"] - depth_min
    pos, neg, handles, labels, zero = _draw_term_segments(ax, values)
    span = max(float(pos.max()), 1e-9)
    for k, score in enumerate(ranked["score"]):
        ax.text(pos[k] + 0.01 * span, k, f"score {score:.2f}", va="center", ha="left", fontsize=8)
    ax.set_yticks(np.arange(n))
    ax.set_yticklabels(
        [f"#{int(r)} mask {m}, IoU {_fmt(i)}" for r, m, i in zip(ranked["rank"], ranked["mask_id"], ranked["iou"])]
    )
    ax.set_ylim(n - 0.5, -0.5)
    ax.set_xlim(min(float(neg.min()) * 1.05, 0), span * 1.15)
    ax.axvline(0, color="black", linewidth=0.8)
    ax.set_xlabel(
        "weighted penalty contribution (dimensionless, lower = better)\n"
        f"depth (relative to the nearest candidate): weighted depth term − {depth_min:.2f}"
    )
    ax.set_ylabel("candidate (rank 1 = chosen)")
    ax.grid(axis="x", color="0.85", linewidth=0.6)
    ax.set_axisbelow(True)
    _term_legend(ax, handles, labels, zero)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def _term_legend(ax: plt.Axes, handles: list, labels: list[str], zero: list[str]) -> None:
    """The terms' legend right of `ax`, with a note naming the terms `zero` for every candidate."""
    if zero:
        handles.append(Patch(facecolor="none", edgecolor="none"))
        labels.append(
            "zero for every candidate,\nnot drawn:\n"
            + "\n".join("· " + (TERM_LABELS[t] if t != "depth" else "depth differences") for t in zero)
        )
    ax.legend(
        handles,
        labels,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8,
        frameon=False,
        handleheight=1.5,
        handlelength=2.4,
        title="term",
        title_fontsize=9,
        alignment="left",
    )


# --------------------------------------------------------------------------------------
# 4. distance of the chosen mask to the image border
# --------------------------------------------------------------------------------------


def _clean(d: np.ndarray) -> np.ndarray:
    a = np.asarray(d, dtype=np.float64).ravel()
    return a[np.isfinite(a)]


def border_distance_summary(distances: Mapping[str, np.ndarray]) -> pd.DataFrame:
    """Per configuration: frames, median distance (px) and share of picks at the border.

    `distances` maps a configuration to the (n_frames,) distances in pixels of its chosen
    best masks to the image border (NaN entries, frames without a pick, are ignored).
    Returns columns `configuration`, `frames` (finite distances), `median_px` (NaN when no
    frame), `share_at_border` (fraction of frames with distance <= `BORDER_TOUCH_PX`, NaN
    when no frame), in the mapping's order.
    """
    rows = []
    for name, d in distances.items():
        a = _clean(d)
        rows.append(
            {
                "configuration": name,
                "frames": int(len(a)),
                "median_px": float(np.median(a)) if len(a) else np.nan,
                "share_at_border": float(np.mean(a <= BORDER_TOUCH_PX)) if len(a) else np.nan,
            }
        )
    return pd.DataFrame(rows, columns=["configuration", "frames", "median_px", "share_at_border"])


def _frame_dots(ax: plt.Axes, data: list[np.ndarray], summary: pd.DataFrame, xmax: float) -> None:
    """One jittered dot per frame on each configuration's row `i` of `data`, its median and share
    at the border written right of `xmax`; "no frames" on a row without a frame."""
    filled = [i for i, a in enumerate(data) if len(a)]
    rng = np.random.default_rng(0)
    for i, a in enumerate(data):
        if len(a):
            ax.scatter(
                a,
                i + rng.uniform(-0.18, 0.18, len(a)),
                s=16,
                marker="o",
                facecolor="white",
                edgecolor="black",
                linewidth=0.8,
                zorder=3,
                label="one frame" if i == filled[0] else None,
            )
            row = summary.iloc[i]
            ax.text(
                xmax * 1.02,
                i,
                f"median {row.median_px:.1f} px, n = {row.frames}\n"
                f"{row.share_at_border:.0%} within {BORDER_TOUCH_PX:g} px",
                va="center",
                ha="left",
                fontsize=8,
            )
        else:
            ax.text(xmax * 0.5, i, "no frames", va="center", ha="center", fontsize=9, style="italic", color="0.25")


def border_distance_figure(distances: Mapping[str, np.ndarray]) -> Figure:
    """Box plot plus individual frames of the chosen masks' distance to the image border.

    `distances` maps a configuration (display order = insertion order, top to bottom) to
    the (n_frames,) distances in pixels (NaN ignored). Each row: a box (quartiles, whiskers
    at 1.5 IQR), one jittered dot per frame, and the median and the share of picks within
    `BORDER_TOUCH_PX` of the border written beside it. A configuration without a frame says
    "no frames". The dotted line marks `BORDER_TOUCH_PX`.
    """
    summary = border_distance_summary(distances)
    names = list(distances)
    n = len(names)
    fig, ax = plt.subplots(figsize=(9.5, 1.5 + 0.7 * max(n, 1)))
    data = [_clean(distances[k]) for k in names]
    xmax = max([float(a.max()) for a in data if len(a)] + [BORDER_TOUCH_PX * 4])
    filled = [i for i, a in enumerate(data) if len(a)]
    if filled:
        ax.boxplot(
            [data[i] for i in filled],
            positions=filled,
            orientation="horizontal",
            widths=0.55,
            patch_artist=True,
            showfliers=False,
            boxprops=dict(facecolor=OKABE_ITO["sky_blue"], edgecolor="black", hatch="///", alpha=0.55),
            medianprops=dict(color="black", linewidth=2.2),
            whiskerprops=dict(color="black"),
            capprops=dict(color="black"),
        )
    _frame_dots(ax, data, summary, xmax)
    ax.axvline(
        BORDER_TOUCH_PX,
        color=OKABE_ITO["vermillion"],
        linestyle=":",
        linewidth=1.6,
        label=f"border contact (≤ {BORDER_TOUCH_PX:g} px)",
    )
    ax.set_yticks(np.arange(n))
    ax.set_yticklabels(names)
    ax.set_ylim(max(n, 1) - 0.5, -0.5)
    ax.set_xlim(-0.03 * xmax, xmax * 1.33)
    ax.set_xlabel("distance of the chosen best mask to the image border (pixels)")
    ax.set_ylabel("weight configuration")
    ax.grid(axis="x", color="0.85", linewidth=0.6)
    ax.set_axisbelow(True)
    handles, labels = ax.get_legend_handles_labels()
    handles.insert(0, Patch(facecolor=OKABE_ITO["sky_blue"], edgecolor="black", hatch="///", alpha=0.55))
    labels.insert(0, "quartiles (box), median (thick line), 1.5 IQR (whiskers)")
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8.5, frameon=False, handlelength=2.4)
    ax.set_title("Distance of the chosen mask to the image border, per configuration")
    fig.tight_layout(rect=(0, 0.4 / fig.get_figheight(), 1, 1))
    return fig


def cell_shift_figure(table: pd.DataFrame, shown: tuple[str, ...], confidence: float) -> Figure:
    """Mean F1 and pick success of the best mask per cell-shift setting (rows, the table's order,
    first on top) for each configuration of `shown` present (a marker each, with its bootstrap
    interval); `table`: binpick.report.tables.cell_shift_table's rows."""
    settings = list(dict.fromkeys(table["setting"]))
    present = [c for c in shown if c in set(table["configuration"])]
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 1.2 + 0.32 * max(len(settings), 1)), sharey=True)
    colours = list(OKABE_ITO.values())
    step = 0.8 / max(len(present), 1)
    for ax, (metric, label) in zip(axes, (("best_f1", "F1 of the best mask"), ("success", "pick success"))):
        for k, configuration in enumerate(present):
            rows = table[table["configuration"] == configuration].set_index("setting").reindex(settings)
            y = np.arange(len(settings)) - 0.4 + step * (k + 0.5)
            mean = rows[metric].to_numpy(np.float64)
            error = np.abs(np.vstack([mean - rows[f"{metric}_low"], rows[f"{metric}_high"] - mean]))
            ax.errorbar(mean, y, xerr=error, fmt="o", ms=4, color=colours[k], label=configuration, capsize=2)
        ax.set_xlim(-0.02, 1.02)
        ax.set_xlabel(f"{label} (mean over the setting's frames, {percent_text(confidence)} bootstrap CI)")
        ax.grid(axis="x", color="0.85", linewidth=0.6)
        ax.set_axisbelow(True)
    axes[0].set_yticks(np.arange(len(settings)))
    axes[0].set_yticklabels(settings)
    axes[0].set_ylim(len(settings) - 0.5, -0.5)
    axes[0].legend(loc="lower left", fontsize=8)
    fig.suptitle("Cell shift: the generator's settings, each scored with weights never tuned on it")
    fig.tight_layout()
    return fig
