"""Independent steps of a stage at once (binpick/core/processes.py)."""

import os
from functools import partial

import pytest

from binpick.core import processes
from binpick.core.errors import DatasetError
from binpick.core.processes import side_by_side


def broken(path: str) -> None:
    raise DatasetError(path, "no depth")


def test_the_calls_run_in_processes_of_their_own_and_return_in_order(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(processes.os, "cpu_count", lambda: 4)
    results = side_by_side(os.getpid, os.getpid, partial(sum, [1, 2]))
    assert results[0] == os.getpid() and os.getpid() not in results[1:2] and results[2] == 3
    monkeypatch.setattr(processes.os, "cpu_count", lambda: 1)  # one core: one after another, here
    assert side_by_side(os.getpid, os.getpid) == [os.getpid(), os.getpid()]


def test_an_error_in_a_forked_call_is_raised_here_naming_the_file(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(processes.os, "cpu_count", lambda: 2)
    with pytest.raises(DatasetError, match="frames/7.png: no depth") as raised:
        side_by_side(partial(sum, [1]), partial(broken, "frames/7.png"))
    assert raised.value.problem == "no depth" and raised.value.path.name == "7.png"
