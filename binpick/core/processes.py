"""Independent steps of a stage at once, on the machine's cores."""

import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any


def side_by_side(*calls: Callable[[], Any]) -> list[Any]:
    """The results of `calls`, in order, run at once: the first in this process, each of the
    others in a forked process of its own (nothing is copied but what they return), as far as
    the machine has cores, else one after another. An error of any call is raised here, the
    first call's first. Every call must be independent of the others' side effects."""
    if len(calls) < 2 or (os.cpu_count() or 1) < 2:
        return [call() for call in calls]
    workers = min(len(calls) - 1, (os.cpu_count() or 1) - 1)
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        futures = [pool.submit(call) for call in calls[1:]]
        first = calls[0]()
        return [first, *(future.result() for future in futures)]
