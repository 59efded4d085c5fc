"""The report's figures: they render the edge cases, draw what they claim, and save."""

import io

import matplotlib
import matplotlib.pyplot as plt
import matplotlib.text
import numpy as np
import pandas as pd
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch

from binpick.report import figures as F
from binpick.report.tables import CONFIDENCE
from binpick.scoring.scorer import SUMMARY_METRICS
from tests.conftest import THESIS_CONFIGURATIONS


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _texts(fig: Figure) -> list[str]:
    """Every text of a figure: axes texts, titles, tick labels, legends, suptitle."""
    return [t.get_text() for t in fig.findobj(matplotlib.text.Text)]


def _png_bytes(fig: Figure) -> int:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    return buf.getbuffer().nbytes


def _png_shows_something(fig: Figure) -> bool:
    """The figure saves as a PNG of its size whose pixels are not all one colour."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=40)
    buf.seek(0)
    pixels = plt.imread(buf)
    width, height = fig.get_size_inches() * 40
    return pixels.shape[:2] == (round(height), round(width)) and bool((pixels != pixels[0, 0]).any())


def _legend_labels(fig: Figure) -> list[str]:
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return [t.get_text() for legend in legends for t in legend.get_texts()]


# --- metrics_figure -------------------------------------------------------------------


def _metrics_table() -> pd.DataFrame:
    configs = [*THESIS_CONFIGURATIONS, "topmost mask"]
    rows = []
    for i, name in enumerate(configs):
        row = {"configuration": name, "missing": False}
        for j, m in enumerate(SUMMARY_METRICS):
            v = 0.3 + 0.08 * i + 0.01 * j
            row[m], row[f"{m}_low"], row[f"{m}_high"] = v, v - 0.05, v + 0.05
        rows.append(row)
    table = pd.DataFrame(rows)
    for m in SUMMARY_METRICS:  # depth_var: zero evaluated frames, every metric undefined
        table.loc[1, [m, f"{m}_low", f"{m}_high"]] = np.nan
    table.loc[3, "missing"] = True  # depth_var_area_shape: results file missing
    table.loc[5, "pickable_rate"] = np.nan  # final: one metric undefined
    table.loc[6, ["iou_low", "iou_high"]] = np.nan  # topmost: a mean without an interval
    return table


def test_metrics_figure_draws_one_bar_per_defined_value_and_labels_the_gaps():
    table = _metrics_table()
    fig = F.metrics_figure(table, CONFIDENCE)
    bars = [p for p in fig.axes[0].patches if p.get_gid() == F.METRIC_BAR_GID]
    # 7 configurations x 5 metrics, minus the all-NaN row (5), the missing row (5), one NaN metric.
    assert len(bars) == 7 * 5 - 5 - 5 - 1
    widths = sorted(round(b.get_width(), 6) for b in bars)
    assert 0.0 not in widths  # undefined values are never drawn as zero bars
    texts = _texts(fig)
    assert sum(t.endswith(": undefined") for t in texts) == 5 + 1
    assert any(t.startswith("missing") for t in texts)
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == list(table["configuration"])
    labels = _legend_labels(fig)
    assert set(F.METRIC_LABELS.values()) <= set(labels)
    assert "95 % bootstrap CI" in labels
    assert _png_bytes(fig) > 20_000


def test_metrics_figure_bars_match_the_values():
    table = _metrics_table().iloc[[0]]
    fig = F.metrics_figure(table, CONFIDENCE)
    bars = [p for p in fig.axes[0].patches if p.get_gid() == F.METRIC_BAR_GID]
    assert sorted(b.get_width() for b in bars) == pytest.approx(sorted(table.loc[0, list(SUMMARY_METRICS)]))
    # distinct hatches, so that the series survive greyscale printing
    assert len({b.get_hatch() for b in bars}) == len(SUMMARY_METRICS)


def test_metrics_figure_all_undefined_and_no_missing_column():
    table = pd.DataFrame({"configuration": ["a", "b"], "iou": [np.nan, np.nan]})
    fig = F.metrics_figure(table, CONFIDENCE)
    assert not [p for p in fig.axes[0].patches if p.get_gid() == F.METRIC_BAR_GID]
    assert sum(t.endswith(": undefined") for t in _texts(fig)) == 2 * len(SUMMARY_METRICS)
    assert set(F.METRIC_LABELS.values()) <= set(_legend_labels(fig))
    assert _png_shows_something(fig)


def test_metrics_figure_rejects_a_table_without_configurations():
    with pytest.raises(ValueError, match="configuration"):
        F.metrics_figure(pd.DataFrame({"iou": [0.5]}), CONFIDENCE)


# --- overlay_montage ------------------------------------------------------------------


def _square(h, w, y0, y1, x0, x1):
    m = np.zeros((h, w), dtype=bool)
    m[y0:y1, x0:x1] = True
    return m


def _panels():
    h, w = 48, 64
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    gt = [_square(h, w, 5, 20, 5, 25), _square(h, w, 25, 40, 30, 55)]
    ring = _square(h, w, 22, 44, 28, 58) & ~_square(h, w, 28, 38, 36, 50)
    return [
        F.OverlayPanel("f_distinct", rgb, gt[0].copy(), gt[1].copy(), gt, 1.0, 0.9),
        F.OverlayPanel("f_same", rgb, ring, ring.copy(), gt, 0.55, 0.55),
        F.OverlayPanel("f_none", rgb, None, None, gt, None, None),
        F.OverlayPanel("f_no_gt", rgb, gt[0], gt[0], [], float("nan"), None),
    ]


def test_overlay_montage_panels_titles_legend_and_no_candidate_note():
    panels = _panels()
    fig = F.overlay_montage(panels, "best vs topmost")
    image_axes = [ax for ax in fig.axes if ax.images]
    assert len(image_axes) == len(panels)
    titles = [ax.get_title() for ax in image_axes]
    assert titles[0].startswith("f_distinct") and "best IoU 1.00" in titles[0] and "topmost IoU 0.90" in titles[0]
    assert "(best = topmost)" in titles[1]
    assert "best IoU n/a" in titles[2] and "topmost IoU n/a" in titles[2]
    texts = _texts(fig)
    assert "no candidate" in texts
    assert "best vs topmost" in texts
    assert len(fig.legends) == 1
    labels = _legend_labels(fig)
    assert any(l.startswith("best mask") for l in labels)
    assert any(l.startswith("topmost mask") for l in labels)
    assert any(l.startswith("ground-truth") for l in labels)
    # panel 0: 2 GT outlines + best outline + topmost outline; best fill is an extra image.
    outlines = [p for p in image_axes[0].patches if isinstance(p, PathPatch)]
    assert len(outlines) == 4
    assert len(image_axes[0].images) == 2
    # the panel without candidate draws only the ground truth
    assert len([p for p in image_axes[2].patches if isinstance(p, PathPatch)]) == 2
    assert len(image_axes[2].images) == 1
    # topmost is dashed and hatched, best solid: distinguishable even when they coincide
    styles = {(p.get_linestyle(), p.get_hatch()) for p in image_axes[1].patches}
    assert ("solid", None) in styles and any(ls != "solid" and hatch for ls, hatch in styles)
    assert _png_bytes(fig) > 20_000


def test_mask_path_keeps_holes_and_handles_empty_and_single_pixel():
    ring = _square(20, 20, 2, 18, 2, 18) & ~_square(20, 20, 7, 13, 7, 13)
    path = F.mask_path(ring)
    assert (path.codes == path.MOVETO).sum() == 2  # outer outline + hole
    outer, hole = path.to_polygons()
    # opposite orientations: the non-zero winding fill leaves the hole empty
    assert np.sign(F._signed_area(outer)) == -np.sign(F._signed_area(hole)) != 0
    assert abs(F._signed_area(outer)) > abs(F._signed_area(hole))
    # rendered, the hole stays empty
    fig = Figure(figsize=(2, 2), dpi=50)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-0.5, 19.5)
    ax.set_ylim(19.5, -0.5)
    ax.set_axis_off()
    ax.add_patch(PathPatch(path, facecolor="black", edgecolor="none"))
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    pixels = np.asarray(canvas.buffer_rgba())[..., 0]  # 100 x 100 px, 5 px per mask pixel
    assert pixels[50, 50] == 255 and pixels[22, 22] == 0  # hole centre (10, 10) white, ring (4, 4) black
    assert F.mask_path(np.zeros((5, 5), bool)) is None
    assert F.mask_path(_square(5, 5, 2, 3, 2, 3)) is not None


def test_the_figure_outlines_are_the_outlines_of_the_shape_score():
    """One outline definition: the overlay paths and the perimeter of the compactness both
    come from `binpick.scoring.features.mask_outlines`."""
    from binpick.scoring.features import contour_perimeter_px, mask_outlines

    mask = _square(30, 30, 2, 28, 2, 28) & ~_square(30, 30, 6, 24, 6, 24)  # a frame ...
    mask |= _square(30, 30, 10, 20, 10, 20) & ~_square(30, 30, 13, 17, 13, 17)  # ... with a ring in its hole
    outlines = mask_outlines(mask.astype(np.uint8))
    assert sorted(depth for _, depth in outlines) == [0, 1, 2, 3]
    path = F.mask_path(mask)
    polygons = path.to_polygons(closed_only=False)
    assert len(polygons) == len(outlines)
    for polygon, (points, depth) in zip(polygons, outlines):
        ordered = points if (F._signed_area(points.astype(float)) > 0) == (depth % 2 == 1) else points[::-1]
        np.testing.assert_array_equal(polygon[:-1], ordered)  # the path closes each outline
    # the perimeter of the shape score is the length of the outer outline (holes and islands left out)
    assert contour_perimeter_px(mask.astype(np.uint8)) == pytest.approx(4 * 25 * 1.0)


def test_overlay_montage_empty_list_renders():
    fig = F.overlay_montage([], "nothing")
    assert "no frames to show" in _texts(fig)
    assert _png_shows_something(fig)


# --- ranked_candidates_figure ---------------------------------------------------------


def _ranked() -> pd.DataFrame:
    rows = []
    for rank, (depth, area, shape, border, sam_iou) in enumerate(
        [(28.2, 0.3, 1.0, 0.2, 0.0), (28.0, 1.5, 0.9, 0.1, 0.05), (29.1, 0.0, 1.1, 3.0, -0.01)], start=1
    ):
        terms = {
            "depth_weighted": depth,
            "var_weighted": 0.0,
            "area_weighted": area,
            "shape_weighted": shape,
            "border_weighted": border,
            "sam_iou_weighted": sam_iou,
            "sam_stability_weighted": 0.01,
            "occlusion_weighted": 0.0,
            "separation_weighted": 0.0,
            "metric_area_weighted": 0.0,
        }
        rows.append(
            {
                "rank": rank,
                "mask_id": 10 + rank,
                **terms,
                "score": sum(terms.values()),
                "iou": [0.96, 0.5, np.nan][rank - 1],
                "precision": 0.9,
                "recall": 0.9,
                "f1": 0.9,
            }
        )
    return pd.DataFrame(rows).iloc[::-1]  # out of order on purpose


def test_ranked_candidates_figure_segments_labels_and_relative_depth():
    fig = F.ranked_candidates_figure(_ranked(), "final", "brick_0_000")
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == [
        "#1 mask 11, IoU 0.96",
        "#2 mask 12, IoU 0.50",
        "#3 mask 13, IoU n/a",
    ]
    segments = [p for p in ax.patches if p.get_gid() == F.TERM_BAR_GID]
    # 6 non-zero terms (var, occlusion and separation are zero everywhere) x 3 candidates
    assert len(segments) == 6 * 3
    depth = [p for p in segments if p.get_facecolor()[:3] == matplotlib.colors.to_rgb(F.TERM_STYLE["depth"][0])]
    # depth relative to the nearest candidate: 0.2, 0.0 (hidden), 1.1
    assert sorted(round(p.get_width(), 6) for p in depth) == [0.0, 0.2, 1.1]
    assert sum(p.get_visible() for p in depth) == 2
    assert "relative to the nearest candidate" in ax.get_xlabel()
    labels = _legend_labels(fig)
    assert F.TERM_LABELS["depth"] in labels and F.TERM_LABELS["border"] in labels
    assert F.TERM_LABELS["var"] not in labels
    assert any("zero for every candidate" in l and F.TERM_LABELS["var"] in l for l in labels)
    # the negative SAM term of rank 3 is drawn left of zero
    assert min(p.get_x() for p in segments) < 0
    texts = _texts(fig)
    assert any(t.startswith("score ") for t in texts)
    assert "brick_0_000" in ax.get_title() and "final" in ax.get_title()
    assert _png_bytes(fig) > 10_000


def test_ranked_candidates_figure_empty_frame():
    fig = F.ranked_candidates_figure(_ranked().iloc[0:0], "final", "f")
    assert "no candidate in this frame" in _texts(fig)
    assert not [p for p in fig.axes[0].patches if p.get_gid() == F.TERM_BAR_GID]
    assert _png_shows_something(fig)


def test_ranked_candidates_figure_of_a_dataset_without_frames():
    fig = F.ranked_candidates_figure(_ranked().iloc[0:0], "final", None)
    assert "no frame in this dataset" in _texts(fig) and "None" not in fig.axes[0].get_title()


def test_the_depth_spread_term_is_called_what_it_is():
    """var_score is a standard deviation of depth, not a variance."""
    assert "standard deviation" in F.TERM_LABELS["var"]
    ranked = _ranked().assign(var_weighted=0.5)
    texts = _texts(F.ranked_candidates_figure(ranked, "final", "f")) + _legend_labels(
        F.ranked_candidates_figure(_ranked(), "final", "f")
    )
    assert any(F.TERM_LABELS["var"] in t for t in texts)
    assert not [t for t in texts if "variance" in t.lower()]


# --- border distance ------------------------------------------------------------------


def test_border_distance_summary_on_a_hand_made_case():
    distances = {
        "depth_only": np.array([0.0, 3.0, 5.0, 40.0, np.nan]),
        "final": np.array([60.0, 100.0, 6.0]),
        "empty": np.array([]),
    }
    s = F.border_distance_summary(distances)
    assert list(s.columns) == ["configuration", "frames", "median_px", "share_at_border"]
    assert list(s["configuration"]) == ["depth_only", "final", "empty"]
    assert list(s["frames"]) == [4, 3, 0]
    assert s["median_px"].iloc[0] == pytest.approx(4.0)
    assert s["median_px"].iloc[1] == pytest.approx(60.0)
    assert s["share_at_border"].iloc[0] == pytest.approx(0.75)  # 0, 3 and 5 px are within 5 px
    assert s["share_at_border"].iloc[1] == pytest.approx(0.0)
    assert np.isnan(s["median_px"].iloc[2]) and np.isnan(s["share_at_border"].iloc[2])


def test_border_distance_figure_boxes_points_medians_and_empty_row():
    distances = {
        "depth_only": np.array([0.0, 0.0, 2.0, 90.0]),
        "empty": np.array([]),
        "final": np.array([60.0, 100.0, 140.0]),
    }
    fig = F.border_distance_figure(distances)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == list(distances)
    texts = _texts(fig)
    assert "no frames" in texts
    assert any(t.startswith("median 1.0 px, n = 4") and "75% within 5 px" in t for t in texts)
    assert any(t.startswith("median 100.0 px, n = 3") for t in texts)
    points = sum(len(c.get_offsets()) for c in ax.collections)
    assert points == 4 + 3
    labels = _legend_labels(fig)
    assert "one frame" in labels and any("border contact" in l for l in labels)
    assert _png_bytes(fig) > 10_000


def test_border_distance_figure_all_empty():
    fig = F.border_distance_figure({"a": np.array([]), "b": np.array([np.nan])})
    assert _texts(fig).count("no frames") == 2
    assert not fig.axes[0].collections  # no frame dots
    assert _png_shows_something(fig)
