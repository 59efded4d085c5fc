"""Independent calls of a stage at once (binpick/core/processes.py)."""

import os
from functools import partial

import pytest

from binpick.core import processes
from binpick.core.errors import DatasetError
from binpick.core.processes import at_once


def broken(path: str) -> None:
    raise DatasetError(path, "no depth")


def test_the_calls_run_in_processes_of_their_own_and_return_in_order(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(processes.os, "cpu_count", lambda: 4)
    results = at_once([os.getpid, os.getpid, partial(sum, [1, 2])])
    assert os.getpid() not in results[:2] and results[2] == 3
    monkeypatch.setattr(processes.os, "cpu_count", lambda: 1)  # one core: one after another, here
    assert at_once([os.getpid, os.getpid]) == [os.getpid(), os.getpid()]
    monkeypatch.setattr(processes.os, "cpu_count", lambda: 4)
    assert at_once([os.getpid]) == [os.getpid()]  # a single call: here


def test_an_error_in_a_forked_call_is_raised_here_naming_the_file(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(processes.os, "cpu_count", lambda: 2)
    with pytest.raises(DatasetError, match="frames/7.png: no depth") as raised:
        at_once([partial(sum, [1]), partial(broken, "frames/7.png")])
    assert raised.value.problem == "no depth" and raised.value.path.name == "7.png"
