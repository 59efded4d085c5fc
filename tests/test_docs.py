"""The README and docs/ as a newcomer reads them on a fresh clone or in a repository browser:
every link and image resolves to a file git holds (and an anchor to a heading of it), nothing
points outside the repository, and the README's headline results are the committed report's."""

import re
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import PROJECT

PAGES = sorted([PROJECT / "README.md", *(PROJECT / "docs").rglob("*.md")])
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")  # [text](target) and ![alt](target)
EXTERNAL = ("http://", "https://", "mailto:")
OUTSIDE = ("../shared", "METHOD.md")  # beside the project where it is developed, absent from a user's clone
REPORT_TABLES = PROJECT / "reports" / "synthetic_bricks" / "tables"
README_LINES = 200


def tracked_files() -> set[str]:
    """The paths git holds (what a fresh clone has before anything runs)."""
    listing = subprocess.run(["git", "ls-files"], cwd=PROJECT, capture_output=True, text=True)
    if listing.returncode != 0:
        pytest.skip(f"not a git checkout: {listing.stderr.strip()}")
    return set(listing.stdout.splitlines())


def heading_anchors(page: Path) -> set[str]:
    """GitHub's anchors of a Markdown page's headings: lower case, punctuation dropped, spaces as hyphens."""
    headings = re.findall(r"^#+ (.+)$", page.read_text(), re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in headings}


def broken_links(page: Path, tracked: set[str], text: str | None = None) -> list[str]:
    """`target (why)` of each link or image of `page` (its `text`, by default the file's) that a
    fresh clone cannot follow."""
    text = re.sub(r"```.*?```", "", page.read_text() if text is None else text, flags=re.S)  # code: no links
    broken = []
    for target in LINK.findall(text):
        if target.startswith(EXTERNAL):
            continue
        path, _, anchor = target.partition("#")
        resolved = (page.parent / path).resolve() if path else page
        try:
            relative = resolved.relative_to(PROJECT).as_posix()
        except ValueError:
            broken.append(f"{target} (outside the repository)")
            continue
        is_folder = any(f.startswith(relative + "/") for f in tracked)
        if relative not in tracked and not is_folder:
            broken.append(f"{target} (not in git)")
        elif anchor and not is_folder and resolved.suffix == ".md" and anchor not in heading_anchors(resolved):
            broken.append(f"{target} (no heading #{anchor})")
    return broken


def test_the_pages_exist_and_the_readme_is_short() -> None:
    docs = [p for p in PAGES if p.parent.name == "docs"]
    assert len(docs) >= 5, docs
    lines = (PROJECT / "README.md").read_text().splitlines()
    assert len(lines) <= README_LINES
    quick_start = next(i for i, line in enumerate(lines) if line.startswith("## Quick start"))
    assert quick_start < 40 and "make repro" in "\n".join(lines[quick_start : quick_start + 10])


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(PROJECT).as_posix() for p in PAGES])
def test_every_link_and_image_resolves_on_a_fresh_clone(page: Path) -> None:
    assert broken_links(page, tracked_files()) == []


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(PROJECT).as_posix() for p in PAGES])
def test_nothing_refers_to_files_outside_the_repository(page: Path) -> None:
    text = page.read_text()
    assert [name for name in OUTSIDE if name in text] == []


def test_a_link_a_fresh_clone_cannot_follow_is_caught() -> None:
    """The check itself: a file git does not hold, a heading the page lacks; a folder git holds
    files in and a heading the page has pass."""
    tracked = {"docs/data.md", "reports/synthetic_bricks/figures/overlays.png"}
    text = "[a](data.md#broken-input) [b](gone.md) ![c](../reports/synthetic_bricks/figures) [d](data.md#nowhere)"
    broken = broken_links(PROJECT / "docs" / "page.md", tracked, text)
    assert broken == ["gone.md (not in git)", "data.md#nowhere (no heading #nowhere)"]


def readme_table(section: str) -> pd.DataFrame:
    """The table of the README's section `section` (its heading): the first column (its first
    `name`, if quoted) as the index, each column as shown."""
    text = (PROJECT / "README.md").read_text().split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    header = [cell.strip() for cell in rows[0].strip("|").split("|")]
    table = []
    for row in rows[1:]:
        cells = [cell.strip() for cell in row.strip("|").split("|")]
        name = re.match(r"`([^`]+)`", cells[0])
        table.append([name.group(1) if name else cells[0], *cells[1:]])
    return pd.DataFrame(table, columns=header).set_index(header[0])


def shown(value: float) -> str:
    return "-" if pd.isna(value) else f"{value:.3f}"


def test_the_readme_results_are_the_committed_reports() -> None:
    """Each number of the README's results table and bin-clearing sentence, to its three decimals."""
    readme = readme_table("Results on the default data")
    t11 = pd.read_csv(REPORT_TABLES / "table11.csv").set_index("configuration")
    thesis = pd.read_csv(PROJECT / "binpick" / "report" / "thesis_numbers.csv", comment="#")
    thesis_f1 = thesis[thesis["table"] == 11].set_index("project_row")["f1"]
    oracle = next(name for name in t11.index if name.startswith("oracle"))
    for name, row in readme.iterrows():
        source = oracle if name.startswith("oracle") else name
        assert source in t11.index, name
        report = t11.loc[source]
        expected = [shown(thesis_f1.get(source)), shown(report["f1"]), shown(report["pickable_rate"])]
        expected.append(shown(report["pick_success"]))
        assert [row["F1, thesis"], row["F1"], row["pickable"], row["pick success"]] == expected, name
    clearing = pd.read_csv(REPORT_TABLES / "bin_clearing.csv").set_index("configuration")
    text = " ".join((PROJECT / "README.md").read_text().split())
    for name in ("final", "depth_only"):
        c = clearing.loc[name]
        share, attempts = f"{c['cleared_share']:.3f}", f"{c['attempts_per_object']:.3f}".rstrip("0").rstrip(".")
        assert f"{c['cleared']} ({share}) at {attempts}" in text, name


def test_the_readme_cell_shift_table_is_the_committed_report() -> None:
    """Every setting of the committed cell-shift table, and each of its cells ('mean [low, high]'
    to two decimals of the configuration and metric its column names)."""
    readme = readme_table("Results in other cells")
    table = pd.read_csv(REPORT_TABLES / "cell_shift.csv").set_index(["setting", "configuration"])
    assert list(readme.index) == list(table.index.get_level_values("setting").unique())
    metrics = {"F1": "best_f1", "pickable": "best_pickable", "pick success": "success"}
    for column in readme.columns:
        configuration, label = re.fullmatch(r"`([^`]+)` (.+)", column).groups()
        m = metrics[label]
        for setting, shown_cell in readme[column].items():
            r = table.loc[(setting, configuration)]
            assert shown_cell == f"{r[m]:.2f} [{r[f'{m}_low']:.2f}, {r[f'{m}_high']:.2f}]", (setting, column)


def test_the_readme_pooled_cell_shift_figures_are_the_committed_report() -> None:
    """The README's differences to `final` over every shifted setting, and its counts of settings
    that keep the goals, are those of the committed `cell_shift_summary.csv`."""
    summary = pd.read_csv(REPORT_TABLES / "cell_shift_summary.csv").set_index("configuration")
    text = " ".join((PROJECT / "README.md").read_text().split())
    for name in ("tuned", "final_metric_area"):
        r = summary.loc[name]
        shown = f"`{name}` {r['best_f1_diff']:+.3f} [{r['best_f1_diff_low']:.3f}, {r['best_f1_diff_high']:.3f}]"
        assert shown in text, shown
    tuned, metric = summary.loc["tuned"], summary.loc["final_metric_area"]
    settings = int(tuned["settings"])
    within = int(tuned["f1_within_margin"]), int(metric["f1_within_margin"])
    assert f"(`tuned` {within[0]} of {settings}, `final_metric_area` {within[1]})" in text
    assert f"({int(tuned['pickable_at_goal'])} and {int(metric['pickable_at_goal'])} of {settings})" in text
