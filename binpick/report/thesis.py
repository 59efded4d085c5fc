"""The thesis's published numbers beside this run's (the report's comparison table).

The numbers are data, `thesis_numbers.csv` beside this module, with their source in its
header: one row per published row of thesis Tables 1, 3 and 11, and the row of the
project's table of the same number it is compared with (`project_row`). The thesis ran
SAM ViT-B on the synthetic Siléane bricks; this project's run may differ in data,
proposer and frames, which the report states beside the table.
"""

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from binpick.core.evaluation import METRICS

THESIS_NUMBERS = Path(__file__).with_name("thesis_numbers.csv")
THESIS = "thesis"
THIS_RUN = "this run"


def read_thesis_numbers(path: Path = THESIS_NUMBERS) -> pd.DataFrame:
    """The thesis's rows: `table` (int), `thesis_row`, `project_row` and `METRICS`."""
    return pd.read_csv(path, comment="#", dtype={"thesis_row": str, "project_row": str})


def thesis_comparison(thesis: pd.DataFrame, project: Mapping[int, pd.DataFrame]) -> pd.DataFrame:
    """Two rows per thesis row, the thesis's numbers then this run's: columns `table`, `row`
    (the thesis's label), `project_row`, `source` (THESIS or THIS_RUN) and `METRICS`.

    `project` maps a table number to this run's table of that number, labelled by its first
    column (Table 1: `instances`, Tables 3 and 11: `configuration`); a row this run lacks or
    left undefined (a configuration not run, missing results) has NaN metrics.
    """
    rows = []
    for _, published in thesis.iterrows():
        ours = project[int(published["table"])]
        match = ours[ours.iloc[:, 0] == published["project_row"]]
        label = {
            "table": int(published["table"]),
            "row": published["thesis_row"],
            "project_row": published["project_row"],
        }
        rows.append({**label, "source": THESIS, **{m: float(published[m]) for m in METRICS}})
        rows.append(
            {
                **label,
                "source": THIS_RUN,
                **{m: float(match[m].iloc[0]) if len(match) and m in match else np.nan for m in METRICS},
            }
        )
    return pd.DataFrame(rows, columns=["table", "row", "project_row", "source", *METRICS])
