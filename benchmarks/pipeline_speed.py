"""DVC round trips on the default data: one weight edit, and a 6-point sweep as DVC experiments.

    python benchmarks/pipeline_speed.py      # after `make repro`, from the project root

1. Weight edit: the border weight of `conf/weights/final.yaml` set to a value not used
   before (else DVC's run cache restores the results without running anything), then
   `dvc repro` (target <= 5 s); the stages it ran are printed. The file is restored and
   `dvc repro` brings the committed results back.
2. Sweep: `dvc exp run --queue -S filter=none,sam_confidence -S area=range,upper_limit,gt_relative`
   (6 experiments; a new `output.top_k` keeps the run cache out of it), then
   `dvc exp run --run-all --jobs 2`, end to end (target <= 30 s); the experiments are
   listed by `dvc exp show` and removed afterwards.

The workspace must be up to date (`dvc status` clean) before it starts.
"""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from arguments import PROJECT, benchmark_arguments  # benchmarks/arguments.py, beside this script

DVC = [sys.executable, "-m", "dvc"]
ENV = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")  # queue workers run `dvc`
WEIGHTS = PROJECT / "conf" / "weights" / "final.yaml"
SWEEP = ["-S", "filter=none,sam_confidence", "-S", "area=range,upper_limit,gt_relative"]
NEW = 1 + time.time_ns() % 997  # a value no earlier run used


def dvc(*args: str) -> subprocess.CompletedProcess:
    result = subprocess.run([*DVC, *args], cwd=PROJECT, env=ENV, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"dvc {' '.join(args)} failed:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}")
    return result


def timed(*args: str) -> tuple[float, subprocess.CompletedProcess]:
    start = time.perf_counter()
    result = dvc(*args)
    return time.perf_counter() - start, result


def weight_edit() -> None:
    text = WEIGHTS.read_text()
    WEIGHTS.write_text(text.replace("border: 10", f"border: {9 + NEW / 1000:.3f}"))
    try:
        seconds, result = timed("repro")
    finally:
        WEIGHTS.write_text(text)
    ran = [line.split("'")[1] for line in result.stdout.splitlines() if line.startswith("Running stage '")]
    restore, _ = timed("repro")
    print(
        f"weight edit -> dvc repro: {seconds:.1f} s (target <= 5 s), stages run: {', '.join(ran)}; "
        f"restoring: {restore:.1f} s"
    )


def sweep() -> None:
    start = time.perf_counter()
    dvc("exp", "run", "--queue", "-n", "bench-sweep", *SWEEP, "-S", f"output.top_k={10 + NEW}")
    _, result = timed("exp", "run", "--run-all", "--jobs", "2")
    seconds = time.perf_counter() - start
    shown = json.loads(dvc("exp", "show", "--json").stdout)
    names = sorted(
        e["name"] for row in shown for e in row.get("experiments") or [] if e["name"].startswith("bench-sweep")
    )
    print(
        f"6-point sweep as DVC experiments (queue + run-all, 2 jobs): {seconds:.1f} s (target <= 30 s); "
        f"{len(names)} experiments in dvc exp show: {', '.join(names)}"
    )
    if names:
        dvc("exp", "remove", *names)


def main() -> None:
    benchmark_arguments(__doc__)
    status = dvc("status", "--json")
    if json.loads(status.stdout or "{}"):
        sys.exit("the workspace is not up to date: run `dvc repro` (make repro) first")
    weight_edit()
    sweep()


if __name__ == "__main__":
    main()
