"""The pick service under load, on loopback: 1, 2 and 4 concurrent clients, each sending the
default data's frames in turn, for 60 s per level, in interleaved rounds.

    python benchmarks/serve_load.py [root]       # after `make repro` (and the serve extra)

Starts `python -m binpick serve` (geometric proposer, `final`) on a free loopback port and
sends one warm-up request; then LEVEL_ROUNDS rounds, each running every level for
SECONDS_PER_LEVEL / LEVEL_ROUNDS: every client sends frame after frame (the frames of the dataset
folder as the pick command's loose files: colour PNG, millimetre depth PNG, intrinsics.json)
until the slice's time has passed, and at most MAX_REQUESTS_PER_LEVEL / LEVEL_ROUNDS per slice.
The levels take turns so that the machine's drift over the minutes of the run (its speed
swings from hour to hour) falls on every level alike, and the throughput ratio of 4 clients to
one is read from the same run. Prints per level, over its slices: the requests, throughput
(answers per second), p50 and p99 latency (seconds from sending a request to its answer) and
errors (must be 0); the ratio of 4 clients' throughput to one's, in all and per round; then
the service's resident memory (VmRSS) after the warm-up, after the levels, and once
MEMORY_REQUESTS requests in all have been answered (one client tops them up, within
MEMORY_SECONDS). Goals: one client p50 <= 0.8 s and p99 <= 1.2 s; 4 clients no error and a
throughput at least one client's; memory growth <= 50 MB over 1,000 requests.
"""

import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
from arguments import PROJECT, benchmark_arguments  # benchmarks/arguments.py, beside this script

from binpick.data.datasets import open_dataset_folder
from binpick.service.client import PickServiceError, request_pick
from binpick.service.files import frame_files

LEVELS = (1, 2, 4)
SECONDS_PER_LEVEL = 60.0  # in all, over the rounds
LEVEL_ROUNDS = 3
MAX_REQUESTS_PER_LEVEL = 1000
MEMORY_REQUESTS = 1000  # the memory goal's span
MEMORY_SECONDS = 900.0  # the top-up's bound


def resident_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for process {pid}")


def start_service(port: int) -> subprocess.Popen:
    command = [sys.executable, "-m", "binpick", "serve", "--port", str(port)]
    process = subprocess.Popen(command, cwd=PROJECT, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while True:
        if process.poll() is not None:
            sys.exit(f"the service did not start: {process.stderr.read()}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=2):
                return process
        except OSError:
            if time.monotonic() > deadline:
                sys.exit("the service did not answer /health in 120 s")
            time.sleep(0.3)


def level(url: str, clients: int, frames: list[dict[str, bytes]], seconds: float, max_requests: int) -> dict:
    """Every client sending frames in turn until `seconds` or `max_requests` are spent: the
    latencies (s), errors and wall time (s)."""
    latencies: list[float] = []
    errors: list[str] = []
    lock = threading.Lock()
    end = time.monotonic() + seconds

    def client(index: int) -> None:
        sent = index
        while time.monotonic() < end:
            with lock:
                if len(latencies) + len(errors) >= max_requests:
                    return
            start = time.perf_counter()
            try:
                files = frames[sent % len(frames)]
                request_pick(url, files["color"], files["depth"], files["intrinsics"], frame_id=f"c{index}-{sent}")
                with lock:
                    latencies.append(time.perf_counter() - start)
            except (PickServiceError, OSError) as error:
                with lock:
                    errors.append(str(error))
            sent += clients

    start = time.perf_counter()
    threads = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return {"latencies": latencies, "errors": errors, "wall_s": time.perf_counter() - start}


def summary(clients: int, slices: list[dict]) -> dict:
    """A level's figures over its slices (`level` results)."""
    latencies = [x for s in slices for x in s["latencies"]]
    errors = [e for s in slices for e in s["errors"]]
    return {
        "clients": clients,
        "requests": len(latencies) + len(errors),
        "throughput_per_s": len(latencies) / sum(s["wall_s"] for s in slices),
        "p50_s": float(np.percentile(latencies, 50)) if latencies else float("nan"),
        "p99_s": float(np.percentile(latencies, 99)) if latencies else float("nan"),
        "errors": len(errors),
        "first_error": errors[0] if errors else None,
    }


def main() -> None:
    args = benchmark_arguments(__doc__, dataset_root=True)
    dataset = open_dataset_folder(args.root)
    frames = [frame_files(dataset.load(frame_id)) for frame_id in dataset.frame_ids]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    process = start_service(port)
    url = f"http://127.0.0.1:{port}"
    try:
        request_pick(
            url, frames[0]["color"], frames[0]["depth"], frames[0]["intrinsics"]
        )  # warm-up: the first answer builds what the picker caches
        memory_start = resident_mb(process.pid)
        print(f"{len(frames)} frames of {args.root}; service pid {process.pid}, {memory_start:.1f} MB after warm-up")
        slices: dict[int, list[dict]] = {clients: [] for clients in LEVELS}
        seconds, max_requests = SECONDS_PER_LEVEL / LEVEL_ROUNDS, MAX_REQUESTS_PER_LEVEL // LEVEL_ROUNDS
        for _ in range(LEVEL_ROUNDS):
            for clients in LEVELS:
                slices[clients].append(level(url, clients, frames, seconds, max_requests))
        print("| clients | requests | answers/s | p50 s | p99 s | errors |")
        print("|---|---|---|---|---|---|")
        levels = {clients: summary(clients, s) for clients, s in slices.items()}
        for r in levels.values():
            figures = f"{r['throughput_per_s']:.2f} | {r['p50_s']:.3f} | {r['p99_s']:.3f} | {r['errors']}"
            first = f" first: {r['first_error']}" if r["errors"] else ""
            print(f"| {r['clients']} | {r['requests']} | {figures} |{first}")
        rounds = [
            summary(LEVELS[-1], [many])["throughput_per_s"] / summary(LEVELS[0], [one])["throughput_per_s"]
            for one, many in zip(slices[LEVELS[0]], slices[LEVELS[-1]])
        ]
        ratio = levels[LEVELS[-1]]["throughput_per_s"] / levels[LEVELS[0]]["throughput_per_s"]
        print(
            f"throughput of {LEVELS[-1]} clients / {LEVELS[0]}: {ratio:.2f} x (goal >= 1); per round "
            + ", ".join(f"{r:.2f}" for r in rounds)
        )
        total = sum(r["requests"] for r in levels.values())
        memory_levels = resident_mb(process.pid)
        top_up = level(url, 1, frames, MEMORY_SECONDS, max(0, MEMORY_REQUESTS - total))
        total += len(top_up["latencies"]) + len(top_up["errors"])
        memory_end = resident_mb(process.pid)
        print(
            f"service memory: {memory_start:.1f} MB after warm-up, {memory_levels:.1f} MB after the levels, "
            f"{memory_end:.1f} MB after {total} requests ({memory_end - memory_start:+.1f} MB; goal <= +50 MB), "
            f"{len(top_up['errors'])} errors in the top-up"
        )
    finally:
        process.terminate()
        process.wait(timeout=30)


if __name__ == "__main__":
    main()
