"""The project root and the command line of a benchmark script: `--help` prints the script's docstring and exits, so
that asking a benchmark what it does never runs it (some edit the project or queue DVC
experiments)."""

import argparse
from pathlib import Path

PROJECT = Path(__file__).resolve().parents[1]  # the project root, which the benchmarks read and run in
DEFAULT_ROOT = PROJECT / "data" / "synthetic_bricks"  # the embedded default


def benchmark_arguments(
    doc: str, dataset_root: bool = False, overrides: bool = False, repeats: bool = False
) -> argparse.Namespace:
    """Parse the command line of the script documented by `doc` (its module docstring): no
    arguments, or an optional dataset folder (`root`, default the embedded synthetic bricks),
    or Hydra overrides of conf/config.yaml (`overrides`, a list); with `repeats`, `--repeats N`
    (timed runs, default 1)."""
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    if dataset_root:
        parser.add_argument(
            "root",
            nargs="?",
            type=Path,
            default=DEFAULT_ROOT,
            help="a dataset folder (default: data/synthetic_bricks, after `make repro`)",
        )
    if overrides:
        parser.add_argument("overrides", nargs="*", help="Hydra overrides of conf/config.yaml")
    if repeats:
        parser.add_argument("--repeats", type=int, default=1, help="timed runs of each measurement (default 1)")
    return parser.parse_args()
