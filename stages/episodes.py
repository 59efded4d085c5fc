"""Stage `episodes`: bin-clearing episodes of one weight configuration on the generator's scenes.

    python stages/episodes.py --configuration final

Builds scenes 0 .. `episodes.scenes` - 1 of the synthetic generator (`synth` params: the
default data's first piles) live in pybullet and clears each with the single-frame pick of
the configuration (binpick/trial/episodes.py); writes `attempts.csv`, `episodes.csv` and
`episode_metrics.json` in `results/bin_clearing/<backend>/<name>/`.
"""

import argparse
import dataclasses
import json
import logging

from binpick.core.compose import bad_input_in_one_line, configure_logging, load_params
from binpick.core.paths import episode_paths
from binpick.picking.picker import Picker
from binpick.trial.episodes import episode_summary, run_episodes

logger = logging.getLogger(__name__)


def main(name: str) -> None:
    configure_logging()
    config = load_params()
    picker = Picker(dataclasses.replace(config, weights=config.configurations[name]), name)
    attempts, episodes = run_episodes(config.synth, picker, config.episodes, config.trial)
    attempts_csv, episodes_csv, metrics_json = episode_paths(config.proposals.backend, name)
    attempts_csv.parent.mkdir(parents=True, exist_ok=True)
    attempts.to_csv(attempts_csv, index=False)
    episodes.to_csv(episodes_csv, index=False)
    summary = episode_summary(attempts, episodes)[name]
    metrics_json.write_text(json.dumps(summary, indent=1) + "\n")
    logger.info("%s: %d bin-clearing episodes, %d of %d objects cleared in %d attempts -> %s", name,
                summary["episodes"], summary["cleared"], summary["objects"], summary["attempts"], episodes_csv)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="The episodes stage as DVC runs it (see dvc.yaml).")
    parser.add_argument("--configuration", required=True, help="a key of `configurations` in params.yaml")
    with bad_input_in_one_line("episodes"):
        main(parser.parse_args().configuration)
