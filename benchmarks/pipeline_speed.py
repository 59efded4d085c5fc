"""DVC round trips on the default data, in one run: what an edit costs and which stages it reruns.

    python benchmarks/pipeline_speed.py      # after `make repro`, from the project root

1. No-op: `dvc repro` on an up-to-date workspace.
2. A weight edit of `final` (its border weight set to a value no run used before, else DVC's
   run cache restores the results without running anything), then `dvc repro` (target
   <= 8 s, beyond it 5 s); and the same for `depth_var`, a configuration without episodes.
3. An edit of one report module (`binpick/report/tables.py`, a comment appended): it reruns
   the config stage, which writes the code identities, and the report only.
4. The 6-point sweep as DVC experiments: `dvc exp run --queue -S filter=none,sam_confidence
   -S area=range,upper_limit,gt_relative`, then `dvc exp run --run-all --jobs 2`, end to end
   (target <= 90 s, beyond it 60 s). DVC's run cache (`.dvc/cache/runs`) is emptied first, so
   that every stage an experiment changes runs (an earlier sweep would otherwise restore
   them); the stages each experiment ran are read from its queue log, the experiments that
   failed from `dvc queue status`; the experiments and their tasks are removed.

Each edit is printed with the seconds of each stage DVC ran (from one "Running stage" line to
the next) and its ratio to the no-op; the edited file is restored and `dvc repro` brings the
committed results back (not timed). Physics and episode frames that earlier runs computed
come from the store of results computed once (binpick/core/memo.py), as they do for a user.
The workspace must be up to date (`dvc status` clean) before it starts.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from arguments import PROJECT, benchmark_arguments  # benchmarks/arguments.py, beside this script

DVC = [sys.executable, "-m", "dvc"]
ENV = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")  # queue workers run `dvc`
SWEEP = ["-S", "filter=none,sam_confidence", "-S", "area=range,upper_limit,gt_relative"]
NEW = 1 + time.time_ns() % 997  # a value no earlier run used
RUNNING = "Running stage '"


def dvc(*args: str) -> subprocess.CompletedProcess:
    result = subprocess.run([*DVC, *args], cwd=PROJECT, env=ENV, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"dvc {' '.join(args)} failed:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}")
    return result


def timed_repro() -> tuple[float, list[tuple[str, float]]]:
    """Seconds of one `dvc repro`, and (stage, seconds) of each stage it ran, in order."""
    start = time.perf_counter()
    process = subprocess.Popen(
        [*DVC, "repro"], cwd=PROJECT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    starts, lines = [], []
    for line in process.stdout:
        lines.append(line)
        if line.startswith(RUNNING):
            starts.append((line.split("'")[1], time.perf_counter()))
    if process.wait() != 0:
        sys.exit("dvc repro failed:\n" + "".join(lines[-60:]))
    end = time.perf_counter()
    stages = [(name, (starts[i + 1][1] if i + 1 < len(starts) else end) - at) for i, (name, at) in enumerate(starts)]
    return end - start, stages


def report(what: str, seconds: float, stages: list[tuple[str, float]], noop: float, target: str = "") -> None:
    ran = ", ".join(f"{name} {s:.1f} s" for name, s in stages) or "none"
    print(f"{what}: {seconds:.1f} s ({seconds / noop:.1f} x the no-op){target}; stages run: {ran}")


def edited_repro(path: Path, old: str, new: str) -> tuple[float, list[tuple[str, float]]]:
    """`dvc repro` timed with `old` replaced by `new` in `path`; then the file restored and the
    committed results brought back."""
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new))
    try:
        return timed_repro()
    finally:
        path.write_text(text)
        timed_repro()


def sweep(noop: float) -> None:
    shutil.rmtree(PROJECT / ".dvc" / "cache" / "runs", ignore_errors=True)
    start = time.perf_counter()
    dvc("exp", "run", "--queue", "-n", "bench-sweep", *SWEEP)
    dvc("exp", "run", "--run-all", "--jobs", "2")
    seconds = time.perf_counter() - start
    failed = [line.split()[1] for line in dvc("queue", "status").stdout.splitlines() if line.endswith("Failed")]
    shown = json.loads(dvc("exp", "show", "--json").stdout)
    names = sorted(
        e["name"] for row in shown for e in row.get("experiments") or [] if e["name"].startswith("bench-sweep")
    )
    print(
        f"6-point sweep as DVC experiments (queue + run-all, 2 jobs): {seconds:.1f} s ({seconds / noop:.1f} x the "
        f"no-op; target <= 90 s, beyond it 60 s); {len(names)} experiments in dvc exp show, "
        f"{len(failed)} failed{': ' + ', '.join(failed) if failed else ''}"
    )
    for name in names:
        log = subprocess.run([*DVC, "queue", "logs", name], cwd=PROJECT, env=ENV, capture_output=True, text=True)
        ran = [line.split("'")[1] for line in log.stdout.splitlines() if line.startswith(RUNNING)]
        print(f"  {name}: {', '.join(ran) or '(no queue log)'}")
    if names:
        dvc("exp", "remove", *names)
    dvc("queue", "remove", "--all")  # the finished and failed tasks


def main() -> None:
    benchmark_arguments(__doc__)
    if json.loads(dvc("status", "--json").stdout or "{}"):
        sys.exit("the workspace is not up to date: run `dvc repro` (make repro) first")
    noop, stages = timed_repro()
    report("no-op dvc repro", noop, stages, noop)
    value = f"border: {9 + NEW / 1000:.3f}"
    for name, old in (("final", "border: 10"), ("depth_var", "border: 0")):
        seconds, stages = edited_repro(PROJECT / "conf" / "weights" / f"{name}.yaml", old, value)
        report(f"weight edit of {name} -> dvc repro", seconds, stages, noop, " (target <= 8 s, beyond it 5 s)")
    module = PROJECT / "binpick" / "report" / "tables.py"
    text = module.read_text()
    seconds, stages = edited_repro(module, text, text + f"\n# benchmark edit {NEW}\n")
    report("edit of binpick/report/tables.py -> dvc repro", seconds, stages, noop)
    sweep(noop)


if __name__ == "__main__":
    main()
