"""Stage `cell_shift`: every weight configuration, and the tune stage's weights, in bin-picking
cells the weights were never tuned for (binpick/shift/cells.py, conf/cell_shift/default.yaml).

    python stages/cell_shift.py

Writes one row per setting, configuration and frame (the best mask's IoU, F1 and pickable
against the rendered ground truth, its physics trial's outcome) to
`results/cell_shift/<backend>/frames.csv` and the means per setting and configuration to
`results/cell_shift/metrics/<backend>.json`. The configurations and their weights are the
score stage's (`configurations.json`, as it scored them). The tuned weights (`tuned`, tuned on the default
data's frames, the home setting's generator) are reported beside the configurations, never
tuned on a setting. The candidates pass the benchmark's own pre-filter and area mode
(`cell_shift.filter`, `cell_shift.area`: the thesis's), not the pipeline's, so that a sweep of
those leaves it as it is. A frame's analysis and a chosen mask's trial come from the store of
results computed once (binpick/core/memo.py) when an earlier run computed them.
"""

import dataclasses
import json
import logging

import yaml

from binpick.core.compose import run_stage
from binpick.core.config import Config, WeightsConfig
from binpick.core.memo import Memo
from binpick.core.paths import TUNED, cell_shift_paths, configurations_path, tune_paths
from binpick.picking.picker import Picker
from binpick.scoring.scorer import read_configurations, weight_vector
from binpick.shift.cells import cell_shift_results, cell_shift_summary
from binpick.synth.generator import require_generated_with

logger = logging.getLogger(__name__)


def main(config: Config) -> None:
    require_generated_with(config.synth)
    configurations = read_configurations(configurations_path(config.dataset.name, config.proposals.backend))
    first = next(iter(configurations))
    shift = config.cell_shift  # its own pre-filter and area mode (conf/cell_shift/default.yaml)
    analysed = dataclasses.replace(config, weights=configurations[first], filter=shift.filter, area=shift.area)
    picker = Picker(analysed, first)
    weights = {name: weight_vector(w) for name, w in configurations.items()}
    tuned = yaml.safe_load(tune_paths(config.dataset.name, config.proposals.backend)["weights"].read_text())
    if isinstance(tuned, dict):  # else the tune stage wrote why it did not tune
        weights[TUNED] = weight_vector(WeightsConfig(**tuned))
    memo = Memo()
    frames = cell_shift_results(config.synth, config.cell_shift, picker, weights, config.trial, memo)
    frames_csv, metrics_json = cell_shift_paths(config.proposals.backend)
    for path in (frames_csv, metrics_json):
        path.parent.mkdir(parents=True, exist_ok=True)
    frames.to_csv(frames_csv, index=False)
    metrics_json.write_text(json.dumps(cell_shift_summary(frames), indent=1) + "\n")
    logger.info(
        "%d settings x %d configurations x %d scenes (%s) -> %s",
        len(config.cell_shift.settings),
        len(weights),
        config.cell_shift.scenes,
        memo.summary(),
        frames_csv,
    )


if __name__ == "__main__":
    run_stage(main, __file__)
