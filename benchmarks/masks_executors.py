"""The masks stage (geometric proposer) on each executor: serial, 1 and 2 local worker
processes, Ray with 2 CPUs; wall time, speed-up against serial, overhead per frame.

Every run proposes the whole default dataset (`data/synthetic_bricks`, written by `dvc repro`
or `stages/py stages/synth.py`) into a fresh temporary cache folder, never data/proposals/,
and its cache files are checked byte for byte against the serial run's. Each executor runs
ROUNDS times, interleaved; the fastest run counts. Run from the project root:

    python benchmarks/masks_executors.py [HYDRA_OVERRIDES...]

Overhead per frame = (wall time x parallel slots - the proposer's own seconds summed over
the frames) / frames: what each frame costs beyond proposing it (loading, hashing and writing
in the driver, sending it to a worker and its records back, starting the workers, and, with
more slots than free cores, contention). Ray's cluster start is timed apart (`ray.init`); the
local processes' start is part of their run. "Other programs" is the share of the cores that
processes outside the benchmark used during the run (Linux /proc): on a shared machine a run
with more than a few percent is slowed by them, and a quiet run is preferred.
"""

import os
import resource
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

from arguments import PROJECT, benchmark_arguments  # benchmarks/arguments.py, beside this script

from binpick.core.compose import compose_conf, to_config
from binpick.core.config import Config, RayExecutorConfig
from binpick.data.datasets import open_dataset
from binpick.proposals.executors import FrameExecutor, ProcessExecutor, RayExecutor, SerialExecutor, available_cores
from binpick.proposals.identity import proposer_identity
from binpick.proposals.runner import build_proposer, propose_dataset

RAY_CPUS = 2
ROUNDS = 3  # each executor runs this many times; the fastest run counts, of those on a quiet machine if any
QUIET = 0.05  # a run is on a quiet machine when other programs used less than this share of the cores meanwhile


def busy_cpu_seconds() -> float:
    """CPU seconds the whole machine has been busy (user, nice, system, irq, softirq; /proc/stat)."""
    user, nice, system, _idle, _iowait, irq, softirq = map(int, Path("/proc/stat").read_text().split()[1:8])
    return (user + nice + system + irq + softirq) / os.sysconf("SC_CLK_TCK")


def own_cpu_seconds() -> float:
    """CPU seconds of this process, its reaped children (the local workers) and its live
    descendants (Ray's raylet and workers)."""
    parents, times = {}, {}
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue  # gone meanwhile
        parents.setdefault(int(fields[1]), []).append(int(entry))
        times[int(entry)] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    descendants, todo = 0.0, list(parents.get(os.getpid(), []))
    while todo:
        pid = todo.pop()
        descendants += times.get(pid, 0.0)
        todo += parents.get(pid, [])
    usage = [resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    return descendants + sum(u.ru_utime + u.ru_stime for u in usage)


def timed_run(name: str, executor: FrameExecutor, slots: int, config: Config, scratch: Path) -> dict:
    """Propose the dataset with `executor` (`slots` parallel workers) into `scratch/<name>`: wall
    time (s), frames, the proposer's seconds summed over them, the cache files' bytes by name, and
    the share of the machine's cores that other programs used meanwhile."""
    dataset = open_dataset(config.dataset)
    cache = scratch / name
    busy, own, start = busy_cpu_seconds(), own_cpu_seconds(), time.perf_counter()
    run = propose_dataset(dataset.frame_ids, dataset.load, executor, proposer_identity(config.proposals), cache)
    wall = time.perf_counter() - start
    others = (busy_cpu_seconds() - busy) - (own_cpu_seconds() - own)
    assert len(run.computed) == len(dataset.frame_ids) and not run.failed, (name, run.failed)
    files = {path.name: path.read_bytes() for path in sorted(cache.iterdir())}
    return {
        "name": name,
        "wall": wall,
        "slots": slots,
        "frames": len(run.computed),
        "proposer_s": sum(run.seconds.values()),
        "files": files,
        "others": max(0.0, others) / (wall * available_cores()),
    }


def main() -> None:
    config = to_config(compose_conf(benchmark_arguments(__doc__, overrides=True).overrides, conf_dir=PROJECT / "conf"))
    root = Path(config.dataset.root)
    if not root.is_dir():
        sys.exit(f"{root}: no dataset; run `dvc repro` or `stages/py stages/synth.py` first")
    make_proposer = partial(build_proposer, config.proposals)
    import ray

    start = time.perf_counter()
    ray.init(num_cpus=RAY_CPUS, include_dashboard=False)
    ray_start = time.perf_counter() - start
    ray_config = RayExecutorConfig("ray", None, RAY_CPUS, 3, 0.0, None)
    executors = {
        "serial": (lambda: SerialExecutor(make_proposer()), 1),
        "processes, 1 worker": (lambda: ProcessExecutor(1, make_proposer), 1),
        "processes, 2 workers": (lambda: ProcessExecutor(2, make_proposer), 2),
        f"ray, {RAY_CPUS} CPUs (tasks)": (lambda: RayExecutor(ray_config, make_proposer, False), RAY_CPUS),
    }
    runs: dict[str, list[dict]] = {name: [] for name in executors}
    with tempfile.TemporaryDirectory(prefix="masks_executors_") as folder:
        for round_ in range(ROUNDS):  # interleaved, so that a busy spell of the machine hits every executor alike
            for name, (build, slots) in executors.items():
                runs[name].append(timed_run(name, build(), slots, config, Path(folder) / str(round_)))
    ray.shutdown()
    report(
        [min(results, key=lambda r: (r["others"] >= QUIET, r["wall"])) for results in runs.values()], ray_start, root
    )


def report(results: list[dict], ray_start: float, root: Path) -> None:
    """One line per executor (`timed_run`'s dicts, serial first); `ray_start` in s."""
    serial = results[0]
    print(
        f"{root}: {serial['frames']} frames, geometric proposer, {available_cores()} cores, fastest of {ROUNDS} "
        f"runs each (of those where other programs used < {QUIET:.0%} of the cores, if any)"
    )
    print(
        f"{'executor':<26} {'wall s':>7} {'speed-up':>8} {'proposer s/frame':>17} {'overhead ms/frame':>18} "
        f"{'other programs':>15}  files"
    )
    for result in results:
        overhead = (result["wall"] * result["slots"] - result["proposer_s"]) / result["frames"]
        same = "identical" if result["files"] == serial["files"] else "DIFFER"
        print(
            f"{result['name']:<26} {result['wall']:7.2f} {serial['wall'] / result['wall']:7.2f}x "
            f"{result['proposer_s'] / result['frames']:17.3f} {overhead * 1000:18.0f} {result['others']:14.0%}  {same}"
        )
    print(f"ray.init (local cluster of {RAY_CPUS} CPUs), not in the figures above: {ray_start:.2f} s")


if __name__ == "__main__":
    main()
