"""Independent calls of a stage at once, on the machine's cores."""

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any


def at_once(calls: list[Callable[[], Any]]) -> list[Any]:
    """The results of `calls`, in order: each call in a forked process of its own, as many at once
    as the machine has cores (each call and its result are pickled on the way), or one after
    another here on one core or for a single call. An error of a call is raised here, the first
    call's first. The calls must not depend on each other's side effects."""
    workers = min(len(calls), os.cpu_count() or 1)
    if workers < 2:
        return [call() for call in calls]
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        futures = [pool.submit(call) for call in calls]
        return [future.result() for future in futures]
