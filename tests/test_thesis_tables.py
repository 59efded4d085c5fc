"""Thesis Tables 2-5 and the comparison with the thesis's numbers.

The pipeline's tables (written by `dvc repro` in a fresh clone of the small default data,
`pipeline_copy`) are checked
against an independent computation from the score stages' per-frame results and the
proposal-quality stage's per-instance table; the table builders on hand-made inputs; the
thesis's numbers against the method page they come from.
"""

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from binpick.core.config import ConfigValueError, FilterConfig
from binpick.core.evaluation import METRICS
from binpick.report.tables import (
    ConfigurationResult,
    prefilter_label,
    table2,
    table2_frame_id,
    table4,
    table4_frame_ids,
    table5,
)
from binpick.report.thesis import THESIS, THIS_RUN, read_thesis_numbers, thesis_comparison
from tests.conftest import PROJECT

METHOD = PROJECT.parent / "shared" / "METHOD.md"


def pipeline_tables(copy: Path) -> tuple[dict[str, pd.DataFrame], Path]:
    reports = copy / "reports" / "synthetic_bricks" / "tables"
    names = ("table1", "table2", "table3", "table4", "table5", "table11", "thesis_comparison")
    return {
        n: pd.read_csv(reports / f"{n}.csv", dtype={"object": str, "frame_id": str}) for n in names
    }, copy / "results" / "synthetic_bricks" / "geometric" / "score"


def test_tables_2_to_5_and_11_equal_an_independent_computation_from_the_per_frame_results(pipeline_copy: Path) -> None:
    tables, results = pipeline_tables(pipeline_copy)
    filtered = pd.read_csv(results / "final" / "per_frame.csv", dtype={"frame_id": str})
    unfiltered = pd.read_csv(results / "without_prefilter" / "final" / "per_frame.csv", dtype={"frame_id": str})
    instances = pd.read_csv(
        pipeline_copy / "reports" / "synthetic_bricks" / "proposal_quality_geometric_instances.csv",
        dtype={"frame_id": str},
    )
    frame_ids = sorted(filtered["frame_id"])
    n = len(frame_ids)
    assert n == yaml.safe_load((pipeline_copy / "params.yaml").read_text())["synth"]["n_scenes"]

    t2 = tables["table2"]  # the ninth frame (brick_0_008 in the default data), or the last
    table2_frame = frame_ids[min(8, n - 1)]
    objects = instances[instances["frame_id"] == table2_frame].sort_values("instance_id")
    assert t2["object"].tolist() == [*map(str, objects["instance_id"]), "mean"]
    for m in METRICS:
        assert t2[m].to_numpy() == pytest.approx([*objects[m], objects[m].mean()])

    t3 = tables["table3"].set_index("configuration")
    for label, who in (("final", "best"), ("topmost mask", "topmost")):
        for m in METRICS:
            assert t3.loc[label, m] == pytest.approx(unfiltered[f"{who}_{m}"].mean())
    assert t3.loc["final", "f1"] != pytest.approx(filtered["best_f1"].mean())  # a real run without the filter

    t4 = tables["table4"]
    spread = [frame_ids[round(i * (n - 1) / 5)] for i in range(6)]  # six frames, evenly spaced (30: 0, 6, ..., 29)
    assert t4["frame_id"].tolist() == [*spread, "mean"]
    rows = unfiltered.set_index("frame_id").loc[spread]
    for m in METRICS:
        assert t4[m].to_numpy() == pytest.approx([*rows[f"topmost_{m}"], rows[f"topmost_{m}"].mean()])

    t5 = tables["table5"]
    assert (
        t5["masks"].tolist() == ["all proposals"] * 2 + ["pre-filter: predicted_iou > 0.8, stability_score > 0.9"] * 2
    )
    assert t5["candidates"].to_numpy() == pytest.approx(
        [unfiltered["candidates"].mean()] * 2 + [filtered["candidates"].mean()] * 2
    )
    assert unfiltered["candidates"].mean() > filtered["candidates"].mean()
    for i, (per_frame, who) in enumerate(
        ((unfiltered, "best"), (unfiltered, "topmost"), (filtered, "best"), (filtered, "topmost"))
    ):
        assert t5.loc[i, "f1"] == pytest.approx(per_frame[f"{who}_f1"].mean())

    t11 = tables["table11"].set_index("configuration")
    for name in ("depth_only", "final"):
        per_frame = pd.read_csv(results / name / "per_frame.csv")
        assert t11.loc[name, "iou"] == pytest.approx(per_frame["best_iou"].mean())
    assert tables["table1"].loc[0, "iou"] == pytest.approx(instances["iou"].mean())
    poses = pd.read_csv(results.parent / "pick" / "final" / "pick_poses.csv")  # Table 11's pick-pose columns
    for label, who in (("final", "best"), ("topmost mask", "topmost")):
        rows = poses[poses["choice"] == who]
        assert len(rows) == n and t11.loc[label, "contact_on_object"] == pytest.approx(rows["on_object"].mean())
        assert t11.loc[label, "surface_distance_mm"] == pytest.approx(rows["surface_distance_mm"].median())
        assert t11.loc[label, "normal_error_deg"] == pytest.approx(rows["normal_error_deg"].median())


def test_the_comparison_puts_this_runs_table_rows_beside_the_thesis_numbers(pipeline_copy: Path) -> None:
    tables, _ = pipeline_tables(pipeline_copy)
    comparison = tables["thesis_comparison"]
    thesis = read_thesis_numbers()
    assert sorted(set(comparison["table"])) == [1, 3, 11] and len(comparison) == 2 * len(thesis)
    ours = comparison[comparison["source"] == THIS_RUN].reset_index(drop=True)
    assert (comparison[comparison["source"] == THESIS]["f1"].to_numpy() == thesis["f1"].to_numpy()).all()
    project = {
        1: tables["table1"].set_index("instances"),
        3: tables["table3"].set_index("configuration"),
        11: tables["table11"].set_index("configuration"),
    }
    for _, row in ours.iterrows():
        assert row["f1"] == pytest.approx(project[row["table"]].loc[row["project_row"], "f1"])
    page = (pipeline_copy / "reports" / "synthetic_bricks" / "README.md").read_text()
    for heading in ("## Table 2:", "## Table 3:", "## Table 4:", "## Table 5:", "## Comparison with the thesis"):
        assert heading in page
    assert "not SAM" in page and "Table 5's numbers are not restated" in page


def test_the_thesis_numbers_are_those_of_the_method_page() -> None:
    if not METHOD.is_file():
        pytest.skip("../shared/METHOD.md is absent (a user's clone)")
    published = {}
    for line in METHOD.read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 6 and re.fullmatch(r"\d+", cells[0]):
            published[(int(cells[0]), cells[1])] = [float(c) for c in cells[2:]]
    thesis = read_thesis_numbers()
    assert {(t, r) for t, r in zip(thesis["table"], thesis["thesis_row"])} == set(published)
    for _, row in thesis.iterrows():
        assert [row[m] for m in METRICS] == published[(row["table"], row["thesis_row"])]


def test_a_comparison_row_this_run_lacks_is_undefined() -> None:
    thesis = pd.DataFrame(
        {
            "table": [11],
            "thesis_row": ["depth_var"],
            "project_row": ["depth_var"],
            "iou": [0.5],
            "precision": [0.5],
            "recall": [0.5],
            "f1": [0.5],
        }
    )
    comparison = thesis_comparison(thesis, {11: pd.DataFrame({"configuration": ["final"], "f1": [0.9]})})
    assert comparison["source"].tolist() == [THESIS, THIS_RUN] and np.isnan(comparison.loc[1, "f1"])


def test_table2_lists_the_objects_of_its_frame_and_their_mean() -> None:
    instances = pd.DataFrame(
        {
            "frame_id": ["a", "b", "b"],
            "instance_id": [1, 2, 1],
            "visible_fraction": [1, 0.5, 0.9],
            "proposal_index": [0, 4, 3],
            **{m: [0.1, 0.6, 0.8] for m in METRICS},
        }
    )
    table = table2(instances, "b")
    assert table["object"].tolist() == ["1", "2", "mean"] and table["iou"].tolist() == pytest.approx([0.8, 0.6, 0.7])
    assert table2(instances, None)["object"].tolist() == ["mean"] and table2(instances, None)["iou"].isna().all()


def test_the_frames_of_tables_2_and_4_default_for_any_dataset_and_are_checked() -> None:
    ids = [f"{i:06d}" for i in range(20)]
    assert table2_frame_id(ids, None) == "000008" and table2_frame_id(ids[:3], None) == "000002"
    assert table2_frame_id([], None) is None and table2_frame_id(ids, "000011") == "000011"
    assert table4_frame_ids(ids, [], 6) == ["000000", "000004", "000008", "000011", "000015", "000019"]
    assert table4_frame_ids(ids, ["000003"], 6) == ["000003"]
    with pytest.raises(ConfigValueError, match=r"report.table2_frame: \['brick_0_008'\] not frame\(s\) of the dataset"):
        table2_frame_id(ids, "brick_0_008")
    with pytest.raises(ConfigValueError, match="report.table4_frames"):
        table4_frame_ids(ids, ["000003", "x"], 6)


def per_frame(candidates: list[int], best_f1: list[float], topmost_f1: list[float]) -> pd.DataFrame:
    rows = {"frame_id": [f"f{i}" for i in range(len(candidates))], "candidates": candidates}
    for who, f1 in (("best", best_f1), ("topmost", topmost_f1)):
        rows |= {f"{who}_{m}": f1 for m in METRICS} | {f"{who}_pickable": [1.0] * len(f1)}
    return pd.DataFrame(rows)


def test_table4_reads_the_topmost_mask_of_the_chosen_frames() -> None:
    table = table4(per_frame([5, 0, 7], [0.9, np.nan, 0.8], [0.2, np.nan, 0.4]), ["f2", "f1"])
    assert table["frame_id"].tolist() == ["f2", "f1", "mean"]
    assert table["f1"].tolist()[:2] == [0.4, pytest.approx(np.nan, nan_ok=True)] and table["f1"].iloc[2] == 0.4
    assert table["candidates"].tolist() == [7, 0, 3.5]


def test_table5_counts_the_candidates_of_both_settings_and_marks_a_missing_run() -> None:
    counts = {"frames_evaluated": 2, "frames_pickability_unknown": 0, "frames_no_candidate": 0}
    filtered = ConfigurationResult("final", counts, per_frame([2, 4], [0.9, 0.7], [0.3, 0.5]))
    unfiltered = ConfigurationResult("final", counts, per_frame([20, 40], [0.5, 0.3], [0.1, 0.1]))
    label = prefilter_label(FilterConfig(predicted_iou_above=0.8, stability_score_above=None))
    assert label == "pre-filter: predicted_iou > 0.8"
    table = table5(filtered, unfiltered, label, 200, 0)
    assert table["masks"].tolist() == ["all proposals"] * 2 + [label] * 2
    assert table["choice"].tolist() == ["best (final)", "topmost mask"] * 2
    assert table["candidates"].tolist() == [30, 30, 3, 3]
    assert table["f1"].tolist() == pytest.approx([0.4, 0.1, 0.8, 0.4])
    missing = table5(filtered, ConfigurationResult("final", None, None), label, 200, 0)
    assert missing["missing"].tolist() == [True, True, False, False] and missing["f1"][:2].isna().all()
    assert prefilter_label(FilterConfig(predicted_iou_above=None, stability_score_above=None)) == "pre-filter: none"
