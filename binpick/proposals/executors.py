"""Where the masks stage's proposer runs: in the stage's process, on local worker processes, or on Ray.

The driver (`binpick.proposals.runner.propose_dataset`) looks every frame up in the cache
and hands an executor only the frames to propose, as an iterator it pulls from (so frames
are loaded while the workers work, a few ahead at most). The executor gives back one
`FrameResult` per frame as each completes, in completion order, and the driver writes that
frame's cache file at once: workers need no shared filesystem and write nothing, and a run
killed part way loses only the frames in flight. A frame travels to a worker as a pickled
`Frame` without its ground truth (`proposer_input`), its records come back as the records.

Each worker builds the proposer once, from a picklable factory of no argument
(`MakeProposer`, e.g. `functools.partial(build_proposer, config)`):
- `SerialExecutor`: the proposer runs in this process, frame after frame (as before executors);
- `ProcessExecutor`: `workers` local processes (spawn start method: no state inherited from
  the driver), one frame each at a time;
- `RayExecutor`: plain Ray tasks (the geometric backend: building it is free), or one Ray actor
  per GPU that loads the model once and takes frames (the SAM backends).

A proposer that raises on a frame fails that frame only: its result holds the error, the
run goes on. A worker process that dies fails the frame it was on (processes: at once, a
new worker takes its place; Ray: once the frame's `max_retries` resubmissions are spent).
"""

import multiprocessing
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, replace
from functools import partial
from multiprocessing.connection import Connection, wait
from typing import Any, Protocol, runtime_checkable

from binpick.core.config import RayExecutorConfig
from binpick.core.frame import Frame
from binpick.proposals.records import MaskRecord

Propose = Callable[[Frame], list[MaskRecord]]
MakeProposer = Callable[[], Propose]  # picklable, no argument: builds the proposer in a worker
RAY_IN_FLIGHT_PER_SLOT = 2  # frames submitted per Ray CPU or actor: the next one waits at the worker, not the driver
WORKER_EXIT_SECONDS = 5.0  # how long a stopping worker process may take before it is terminated


@dataclass(frozen=True)
class FrameResult:
    """One frame's proposals, or why it has none."""

    frame_id: str
    records: list[MaskRecord] | None  # None when `error` is set
    seconds: float  # proposer wall time in the worker, s (0 when it did not run)
    error: str | None = None  # what failed: "<exception type>: <message> (<file>:<line>)", or the lost worker


@runtime_checkable
class FrameExecutor(Protocol):
    def run(self, frames: Iterable[Frame]) -> Iterator[FrameResult]:
        """One result per frame of `frames` (pulled as workers free up), in completion order."""


def describe(error: BaseException) -> str:
    """`error` on one line: its type, message and, when it has a traceback, where it was raised."""
    text = f"{type(error).__name__}: {' '.join(str(error).split())}"
    frames = traceback.extract_tb(error.__traceback__)
    return f"{text} ({os.path.basename(frames[-1].filename)}:{frames[-1].lineno})" if frames else text


def proposer_input(frame: Frame) -> Frame:
    """The frame as a proposer sees it, whatever the executor: pixels, intrinsics and camera
    pose, no ground truth (which no proposer reads; a 640x480 frame pickles to about 2 MB)."""
    return replace(frame, instances=None, depth_gt_m=None)


def timed_proposal(propose: Propose, frame: Frame) -> FrameResult:
    """`propose(frame)` and its wall time; an Exception it raises becomes the result's error
    (a KeyboardInterrupt or SystemExit is raised on)."""
    start = time.perf_counter()
    try:
        records = propose(frame)
    except Exception as exc:
        return FrameResult(frame.frame_id, None, time.perf_counter() - start, describe(exc))
    return FrameResult(frame.frame_id, records, time.perf_counter() - start)


def available_cores() -> int:
    """The CPU cores this process may run on (its affinity mask, else the machine's cores)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


class SerialExecutor:
    """The proposer in this process, each frame as the driver hands it over."""

    def __init__(self, propose: Propose) -> None:
        self.propose = propose

    def run(self, frames: Iterable[Frame]) -> Iterator[FrameResult]:
        for frame in frames:
            yield timed_proposal(self.propose, frame)


def limit_threads(threads: int) -> None:
    """Run OpenCV (and with it the geometric proposer's own threads,
    `binpick.proposals.geometric.on_threads`), and torch when the proposer loaded it, on `threads`
    threads each: with one worker per core their own thread pools would only compete for the cores
    (about 5 % of a geometric frame on 2 cores). Results do not depend on it (tests/test_executors.py)."""
    import cv2

    cv2.setNumThreads(threads)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)


def worker_main(connection: Connection, make_proposer: MakeProposer, threads: int) -> None:
    """A local worker process: build the proposer (libraries on `threads` threads), then answer
    every frame received with its `FrameResult`, until None or the driver's end of the pipe
    closes. When the proposer cannot be built it answers the first frame with the error's text
    (a str) and exits."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # on Ctrl-C the driver stops its workers
    try:
        propose = make_proposer()
    except Exception as exc:
        connection.recv()
        connection.send(describe(exc))
        return
    limit_threads(threads)
    try:
        while (frame := connection.recv()) is not None:
            connection.send(timed_proposal(propose, frame))
    except (EOFError, BrokenPipeError):  # the driver is gone (killed): nothing to report to
        return


class WorkerStartError(RuntimeError):
    """A worker could not build the proposer (a missing checkpoint, say): the run stops, as a
    serial run stops when the stage builds its proposer."""


class LocalWorker:
    """One worker process (`worker_main`), its end of the pipe and the frame it is on."""

    def __init__(self, context: multiprocessing.context.BaseContext, make_proposer: MakeProposer, threads: int) -> None:
        self.connection, child = context.Pipe()
        self.process = context.Process(target=worker_main, args=(child, make_proposer, threads), daemon=True)
        self.process.start()
        child.close()
        self.frame: Frame | None = None

    def give(self, frame: Frame) -> None:
        self.connection.send(frame)
        self.frame = frame

    def take(self) -> FrameResult | None:
        """The result of its frame once it is there (None while it works); the frame's failure
        when the process died on it. Raises WorkerStartError when it could not build the proposer."""
        if not self.connection.poll() and self.process.is_alive():
            return None
        frame_id = self.frame.frame_id
        self.frame = None
        try:
            message = self.connection.recv()
        except (EOFError, OSError):
            self.process.join(WORKER_EXIT_SECONDS)
            return FrameResult(
                frame_id,
                None,
                0.0,
                f"worker process {self.process.pid} died on this frame (exit code {self.process.exitcode})",
            )
        if isinstance(message, str):
            raise WorkerStartError(f"a worker process could not build the proposer: {message}")
        return message

    def stop(self) -> None:
        """End the process: asked to when idle, terminated when still on a frame (an interrupted run)."""
        if self.frame is None and self.process.is_alive():
            try:
                self.connection.send(None)
                self.process.join(WORKER_EXIT_SECONDS)
            except OSError:
                pass
        if self.process.is_alive():
            self.process.terminate()
            self.process.join()
        self.connection.close()


class ProcessExecutor:
    """`workers` local worker processes, one frame each at a time, their libraries' threads
    sharing the cores (`limit_threads`); the driver keeps as many frames loaded ahead, so that a
    worker that finishes gets its next frame at once."""

    def __init__(self, workers: int, make_proposer: MakeProposer) -> None:
        self.workers, self.make_proposer = workers, make_proposer

    def run(self, frames: Iterable[Frame]) -> Iterator[FrameResult]:
        context = multiprocessing.get_context("spawn")
        frames, ahead = iter(frames), []
        start = partial(LocalWorker, context, self.make_proposer, max(1, available_cores() // self.workers))
        workers = [start() for _ in range(self.workers)]
        try:
            while True:
                ahead += [frame for _, frame in zip(range(self.workers - len(ahead)), frames)]
                for index, worker in enumerate(workers):
                    if worker.frame is None and ahead:
                        if not worker.process.is_alive():  # died between frames
                            worker.stop()
                            workers[index] = worker = start()
                        worker.give(ahead.pop(0))
                busy = [worker for worker in workers if worker.frame is not None]
                if not busy:
                    return
                ahead += [frame for _, frame in zip(range(self.workers - len(ahead)), frames)]  # load while they work
                wait([worker.connection for worker in busy] + [worker.process.sentinel for worker in busy])
                for worker in busy:
                    if (result := worker.take()) is not None:
                        yield result
        finally:
            for worker in workers:
                worker.stop()


def propose_task(make_proposer: MakeProposer, frame: Frame) -> FrameResult:
    """A Ray task of one CPU: one frame, its proposer built in the task (free for the geometric
    backend), its libraries on one thread."""
    propose = make_proposer()
    limit_threads(1)
    return timed_proposal(propose, frame)


class ModelActor:
    """A Ray actor holding one proposer (a SAM model on its GPU), loaded once, proposing the frames it is sent."""

    def __init__(self, make_proposer: MakeProposer) -> None:
        self.propose = make_proposer()

    def propose_frame(self, frame: Frame) -> FrameResult:
        return timed_proposal(self.propose, frame)


class RayExecutor:
    """Frames on a Ray cluster (`config`: the one at `address`, else a local one of `num_cpus`
    CPUs; an already initialised Ray is used as it is). With `model_actors`, on actors each
    holding a proposer (`gpus_per_actor` GPUs each), else on plain tasks of one CPU. A frame is
    resubmitted up to `max_retries` times when its worker process or node is lost."""

    def __init__(self, config: RayExecutorConfig, make_proposer: MakeProposer, model_actors: bool) -> None:
        self.config, self.make_proposer, self.model_actors = config, make_proposer, model_actors

    def run(self, frames: Iterable[Frame]) -> Iterator[FrameResult]:
        import ray  # only a run on Ray pays for importing it

        started = not ray.is_initialized()
        if started and self.config.address is not None:
            ray.init(address=self.config.address)
        elif started:
            ray.init(num_cpus=self.config.num_cpus, include_dashboard=False)
        pool = (
            RayActors(ray, self.config, self.make_proposer)
            if self.model_actors
            else RayTasks(ray, self.config, self.make_proposer)
        )
        try:
            yield from stream_on_ray(ray, pool, frames)
        finally:
            pool.release()
            if started:
                ray.shutdown()


def stream_on_ray(ray: Any, pool: "RayTasks | RayActors", frames: Iterable[Frame]) -> Iterator[FrameResult]:
    """Submit frames to `pool` (at most RAY_IN_FLIGHT_PER_SLOT per slot in flight) and give each
    result as it completes; a frame whose worker was lost for good gets its failure."""
    frames, pending = iter(frames), {}
    while True:
        while len(pending) < RAY_IN_FLIGHT_PER_SLOT * pool.slots() and (frame := next(frames, None)) is not None:
            pending[pool.submit(frame)] = frame.frame_id
        if not pending:
            return
        (ready,), _ = ray.wait(list(pending), num_returns=1)
        frame_id = pending.pop(ready)
        try:
            yield ray.get(ready)
        except ray.exceptions.RayError as exc:
            pool.lost(ready, exc)
            yield FrameResult(
                frame_id,
                None,
                0.0,
                f"failed on Ray (a lost worker is retried up to "
                f"executor.max_retries={pool.config.max_retries} times): "
                f"{describe(exc)[:500]}",
            )
        else:
            pool.done(ready)


class RayTasks:
    """Plain Ray tasks of one CPU each; as many slots as the cluster has CPUs."""

    def __init__(self, ray: Any, config: RayExecutorConfig, make_proposer: MakeProposer) -> None:
        self.ray, self.config = ray, config
        self.task = ray.remote(propose_task).options(num_cpus=1, max_retries=config.max_retries)
        self.make_proposer = ray.put(make_proposer)
        self.cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.pending: set = set()

    def slots(self) -> int:
        return self.cpus

    def submit(self, frame: Frame) -> Any:
        ref = self.task.remote(self.make_proposer, frame)
        self.pending.add(ref)
        return ref

    def done(self, ref: Any) -> None:
        self.pending.discard(ref)

    def lost(self, ref: Any, error: BaseException) -> None:
        """A frame failed on Ray (its retries spent, or its task raised): a task leaves nothing to clean up."""
        self.pending.discard(ref)

    def release(self) -> None:
        """Cancel the tasks still in flight (an interrupted run)."""
        for ref in self.pending:
            self.ray.cancel(ref)


class RayActors:
    """`ModelActor`s, each restarted (its model reloaded) up to `max_retries` times when its
    process dies, the frame it was on retried; a frame goes to the actor with the fewest in flight."""

    def __init__(self, ray: Any, config: RayExecutorConfig, make_proposer: MakeProposer) -> None:
        self.ray, self.config = ray, config
        count = config.actors or self.default_count()
        actor = ray.remote(ModelActor).options(
            num_cpus=1,
            num_gpus=config.gpus_per_actor,
            max_restarts=config.max_retries,
            max_task_retries=config.max_retries,
        )
        self.actors = [actor.remote(make_proposer) for _ in range(count)]
        self.load = {index: 0 for index in range(count)}  # frames in flight per live actor
        self.on: dict[Any, int] = {}  # in-flight ref -> its actor
        self.death = "none"  # why the last actor that died for good died

    def default_count(self) -> int:
        """One actor per `gpus_per_actor` GPUs of the cluster (per CPU when 0)."""
        resources = self.ray.cluster_resources()
        if self.config.gpus_per_actor == 0:
            return max(1, int(resources.get("CPU", 1)))
        count = int(resources.get("GPU", 0) // self.config.gpus_per_actor)
        if count < 1:
            raise RuntimeError(
                f"the Ray cluster has {resources.get('GPU', 0)} GPUs, too few for one model actor "
                f"of executor.gpus_per_actor={self.config.gpus_per_actor}: set executor.gpus_per_actor=0 "
                f"and executor.actors to run the model on CPUs"
            )
        return count

    def slots(self) -> int:
        if not self.load:
            raise RuntimeError(
                f"every model actor died, its restarts (executor.max_retries) spent; the last: {self.death}"
            )
        return len(self.load)

    def submit(self, frame: Frame) -> Any:
        index = min(self.load, key=self.load.__getitem__)
        ref = self.actors[index].propose_frame.remote(frame)
        self.load[index] += 1
        self.on[ref] = index
        return ref

    def done(self, ref: Any) -> None:
        index = self.on.pop(ref)
        if index in self.load:
            self.load[index] -= 1

    def lost(self, ref: Any, error: BaseException) -> None:
        """A frame failed on Ray: its actor, when dead for good, takes no more frames."""
        index = self.on[ref]
        self.done(ref)
        if isinstance(error, self.ray.exceptions.ActorDiedError):
            self.load.pop(index, None)
            self.death = describe(error)[:500]

    def release(self) -> None:
        """End the actors (and free their GPUs)."""
        for actor in self.actors:
            self.ray.kill(actor)
