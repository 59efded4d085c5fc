"""Time `generate_dataset` for the default synth config (conf/synth/default.yaml) into a temporary folder.

Prints the total and per-scene wall time and the machine's CPU count. Run from the
project root: `python benchmarks/synth_speed.py`.
"""

import os
import tempfile
import time
from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from binpick.core.config import Config  # registers the config schema
from binpick.synth.generator import generate_dataset

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


def default_config() -> Config:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return OmegaConf.to_object(compose(config_name="config"))  # type: ignore[return-value]


def main() -> None:
    synth = default_config().synth
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        counts = generate_dataset(synth, Path(tmp) / "synthetic_bricks")
        seconds = time.perf_counter() - start
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"synth: {len(counts)} scenes ({sum(counts.values())} bricks) at {synth.width}x{synth.height} "
          f"in {seconds:.1f} s = {seconds / max(len(counts), 1):.2f} s/scene; "
          f"CPUs: {os.cpu_count()} ({usable} usable by this process)")


if __name__ == "__main__":
    main()
