"""Stage `episodes`: bin-clearing episodes of one weight configuration on the generator's scenes.

    python stages/episodes.py --configuration final

Builds scenes 0 .. `episodes.scenes` - 1 of the synthetic generator (`synth` params: the
default data's first piles) live in pybullet and clears each with the single-frame pick of
the configuration (binpick/trial/episodes.py); writes `attempts.csv` and `episodes.csv` in
`results/bin_clearing/<backend>/<name>/` and
its summary `results/bin_clearing/metrics/<backend>/<name>.json`. The frames that an earlier run
of any configuration rendered and proposed come from the store of results computed once
(binpick/core/memo.py).

With `area.mode=gt_relative` (a sweep's point, say) no episode runs: that area term reads the
dataset's ground truth when it scores, and a cell's frames come without. The summary then holds
only `{"not_run": <why>}`, the CSVs are not written, and the report's bin-clearing table says so.
"""

import dataclasses
import json
import logging

from binpick.core.compose import configuration_parser, run_configuration_stage
from binpick.core.config import Config
from binpick.core.memo import Memo
from binpick.core.paths import episode_paths
from binpick.picking.picker import Picker
from binpick.synth.generator import require_generated_with
from binpick.trial.episodes import episode_summary, run_episodes

logger = logging.getLogger(__name__)


NOT_RUN = (
    "area.mode=gt_relative reads the ground truth when it scores, and a cell's frames come without it "
    "(the pick command refuses it too)"
)


def main(config: Config, configuration: str) -> None:
    attempts_csv, episodes_csv, metrics_json = episode_paths(config.proposals.backend, configuration)
    for path in (attempts_csv, metrics_json):
        path.parent.mkdir(parents=True, exist_ok=True)
    if config.area.mode == "gt_relative":
        metrics_json.write_text(json.dumps({"not_run": NOT_RUN}, indent=1) + "\n")
        logger.warning("%s: no bin-clearing episodes: %s -> %s", configuration, NOT_RUN, metrics_json)
        return
    require_generated_with(config.synth)
    picker = Picker(dataclasses.replace(config, weights=config.configurations[configuration]), configuration)
    memo = Memo()
    attempts, episodes = run_episodes(config.synth, picker, config.episodes, config.trial, memo)
    attempts.to_csv(attempts_csv, index=False)
    episodes.to_csv(episodes_csv, index=False)
    summary = episode_summary(attempts, episodes)[configuration]
    metrics_json.write_text(json.dumps(summary, indent=1) + "\n")
    logger.info(
        "%s: %d bin-clearing episodes, %d of %d objects cleared in %d attempts (%s) -> %s",
        configuration,
        summary["episodes"],
        summary["cleared"],
        summary["objects"],
        summary["attempts"],
        memo.summary(),
        episodes_csv,
    )


if __name__ == "__main__":
    run_configuration_stage(main, configuration_parser("episodes"))
