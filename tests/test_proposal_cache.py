"""The per-frame proposal cache and the masks stage's loop: reuse, recompute, corrupt files,
files kept aside rather than deleted, atomic writes."""

import errno
import json
import logging
import os
import re
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pathspec
import pytest

from binpick.core.frame import Frame, Intrinsics
from binpick.core.paths import proposals_dir, set_aside_proposals_dir
from binpick.proposals.cache import cache_path, config_hash, frame_content_hash, load_cached, write_cached
from binpick.proposals.records import MaskRecord, make_record
from binpick.proposals.runner import propose_dataset
from binpick.scoring.features import write_features
from tests.conftest import PROJECT

H, W = 24, 32
CONFIG = {"backend": "geometric", "k": 1}


def make_frame(frame_id: str, value: int) -> Frame:
    rgb = np.full((H, W, 3), value, dtype=np.uint8)
    depth = np.full((H, W), 1.0, dtype=np.float32)
    return Frame(frame_id, rgb, depth, Intrinsics(W, H, 40.0, 40.0, 15.5, 11.5), None)


class CountingProposer:
    """Proposes one square per frame (or nothing) and counts its calls."""

    def __init__(self, empty: bool = False) -> None:
        self.calls: list[str] = []
        self.empty = empty

    def __call__(self, frame: Frame) -> list[MaskRecord]:
        self.calls.append(frame.frame_id)
        if self.empty:
            return []
        mask = np.zeros((H, W), bool)
        mask[2:8, 3:9] = True
        return [make_record(mask, 0.9, 0.95, [[5, 5]], [0, 0, W, H], "geometric")]


@pytest.fixture
def frames() -> dict[str, Frame]:
    return {f"f{i}": make_frame(f"f{i}", 10 * i) for i in range(3)}


@pytest.fixture
def cache(tmp_path: Path) -> Path:
    """A proposal cache folder laid out as the masks stage's (its set-aside folder is a sibling)."""
    return tmp_path / proposals_dir("ds", "geometric")


def run(frames: dict[str, Frame], proposer: CountingProposer, cache: Path, config: dict | None = None):
    return propose_dataset(sorted(frames), frames.__getitem__, proposer, config or CONFIG, cache)


def names(folder: Path) -> list[str]:
    """The names of every file in `folder`, hidden ones included; [] when it does not exist."""
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


def test_second_run_reuses_everything(frames, cache: Path) -> None:
    proposer = CountingProposer()
    first = run(frames, proposer, cache)
    second = run(frames, proposer, cache)
    assert first.computed == ["f0", "f1", "f2"] and second.reused == ["f0", "f1", "f2"]
    assert proposer.calls == ["f0", "f1", "f2"]
    assert names(cache) == ["f0.json", "f1.json", "f2.json"]  # no temporary file left behind
    assert names(set_aside_proposals_dir(cache)) == []


def test_changed_proposer_config_recomputes_and_the_old_files_come_back(frames, cache: Path) -> None:
    proposer = CountingProposer()
    run(frames, proposer, cache)
    again = run(frames, proposer, cache, {"backend": "geometric", "k": 2})
    assert again.computed == ["f0", "f1", "f2"] and again.outdated == ["f0", "f1", "f2"] and len(proposer.calls) == 6
    assert len(names(set_aside_proposals_dir(cache))) == 3
    back = run(frames, proposer, cache)
    assert back.restored == ["f0", "f1", "f2"] and back.computed == [] and len(proposer.calls) == 6
    assert len(names(set_aside_proposals_dir(cache))) == 3  # now the k=2 files
    assert names(cache) == ["f0.json", "f1.json", "f2.json"]


def test_changed_frame_content_recomputes_only_that_frame(frames, cache: Path) -> None:
    proposer = CountingProposer()
    run(frames, proposer, cache)
    old = cache_path(cache, "f1").read_bytes()
    frames["f1"] = make_frame("f1", 99)
    again = run(frames, proposer, cache)
    assert again.computed == ["f1"] and again.reused == ["f0", "f2"] and again.outdated == ["f1"]
    (kept,) = set_aside_proposals_dir(cache).iterdir()
    assert kept.name.startswith("f1.") and kept.read_bytes() == old


def test_empty_record_list_is_a_valid_cached_result(frames, cache: Path) -> None:
    proposer = CountingProposer(empty=True)
    run(frames, proposer, cache)
    again = run(frames, proposer, cache)
    assert again.reused == ["f0", "f1", "f2"] and len(proposer.calls) == 3
    assert json.loads(cache_path(cache, "f0").read_text())["records"] == []


@pytest.mark.parametrize(
    "damage",
    [
        lambda text: text[: len(text) // 2],  # truncated
        lambda text: "",  # empty
        lambda text: "\x00\x01garbage",  # not JSON
        lambda text: text.replace('"area": 36', '"area": 35'),  # schema broken: area does not match the mask
        lambda text: text.replace('"counts"', '"kounts"'),  # not an RLE
    ],
)
def test_corrupt_cache_file_is_detected_kept_aside_recomputed_and_reported(frames, cache: Path, damage, caplog) -> None:
    proposer = CountingProposer()
    run(frames, proposer, cache)
    path = cache_path(cache, "f2")
    damaged = damage(path.read_text())
    path.write_text(damaged)
    again = run(frames, proposer, cache)
    assert again.corrupt == ["f2"] and again.computed == ["f2"]
    assert "f2.json: corrupt proposal cache" in caplog.text
    frame = frames["f2"]
    cached = load_cached(path, frame_content_hash(frame), config_hash(CONFIG), frame.shape)
    assert cached is not None and len(cached.records) == 1  # repaired
    (kept,) = set_aside_proposals_dir(cache).iterdir()
    assert kept.read_text() == damaged


def test_frames_gone_from_the_dataset_are_kept_aside_and_restored(frames, cache: Path) -> None:
    proposer = CountingProposer()
    run(frames, proposer, cache)
    original = cache_path(cache, "f0").read_bytes()
    gone = frames.pop("f0")
    again = run(frames, proposer, cache)
    assert again.stale == ["f0"] and names(cache) == ["f1.json", "f2.json"]
    frames["f0"] = gone
    back = run(frames, proposer, cache)
    assert back.restored == ["f0"] and back.reused == ["f1", "f2"] and proposer.calls == ["f0", "f1", "f2"]
    assert cache_path(cache, "f0").read_bytes() == original and names(set_aside_proposals_dir(cache)) == []


def test_two_roots_under_one_dataset_name_keep_both_contents(frames, cache: Path, caplog) -> None:
    caplog.set_level(logging.INFO)
    other_root = {"f0": make_frame("f0", 200), "f1": make_frame("f1", 210)}  # same ids, other pixels
    proposer = CountingProposer()
    run(frames, proposer, cache)
    switched = run(other_root, proposer, cache)
    assert switched.outdated == ["f0", "f1"] and switched.stale == ["f2"] and names(cache) == ["f0.json", "f1.json"]
    assert "1 no longer in the dataset" in caplog.text
    first_again = run(frames, proposer, cache)
    second_again = run(other_root, proposer, cache)
    assert first_again.restored == ["f0", "f1", "f2"] and second_again.restored == ["f0", "f1"]
    assert len(proposer.calls) == 5  # every frame content proposed once
    assert len(names(set_aside_proposals_dir(cache))) == 3  # f0 and f1 of the first root, f2


def test_a_corrupt_set_aside_file_is_not_restored(frames, cache: Path, caplog) -> None:
    proposer = CountingProposer()
    run(frames, proposer, cache)
    gone = frames.pop("f0")
    run(frames, proposer, cache)
    (kept,) = set_aside_proposals_dir(cache).iterdir()
    kept.write_text(kept.read_text().replace('"counts"', '"kounts"'))
    frames["f0"] = gone
    back = run(frames, proposer, cache)
    assert back.restored == [] and back.computed == ["f0"] and proposer.calls == ["f0", "f1", "f2", "f0"]
    assert f"{kept.name}: corrupt proposal cache" in caplog.text and kept.exists()


def test_unreadable_files_of_no_frame_are_kept_aside_by_their_bytes(frames, cache: Path) -> None:
    cache.mkdir(parents=True)
    (cache / "junk.json").write_bytes(b"\x00not json")
    (cache / "odd.json").write_text(json.dumps({"frame_hash": "../../escape", "proposer_hash": "x"}))
    again = run(frames, CountingProposer(), cache)
    assert again.stale == ["junk", "odd"] and names(cache) == ["f0.json", "f1.json", "f2.json"]
    junk, odd = names(set_aside_proposals_dir(cache))
    assert re.fullmatch(r"junk\.corrupt-[0-9a-f]{16}\.json", junk) and re.fullmatch(
        r"odd\.corrupt-[0-9a-f]{16}\.json", odd
    )
    assert (set_aside_proposals_dir(cache) / junk).read_bytes() == b"\x00not json"


def test_interrupted_run_keeps_finished_frames(frames, cache: Path) -> None:
    class Interrupted(CountingProposer):
        def __call__(self, frame: Frame) -> list[MaskRecord]:
            if frame.frame_id == "f2":
                raise KeyboardInterrupt
            return super().__call__(frame)

    with pytest.raises(KeyboardInterrupt):
        run(frames, Interrupted(), cache)
    proposer = CountingProposer()
    resumed = run(frames, proposer, cache)
    assert resumed.reused == ["f0", "f1"] and proposer.calls == ["f2"]


@pytest.fixture
def writes_fail_midway(monkeypatch: pytest.MonkeyPatch) -> Callable[[BaseException], None]:
    """`fail_with(error)`: from then on every file opened for writing takes half of what is
    written to it, then raises `error` (a full disk, a file-size limit, an interrupt)."""
    real_open = Path.open

    class FailsMidway:
        def __init__(self, file, error: BaseException) -> None:
            self.file, self.error = file, error

        def write(self, data) -> int:
            self.file.write(data[: len(data) // 2])
            self.file.flush()
            raise self.error

        def __enter__(self) -> "FailsMidway":
            return self

        def __exit__(self, *exc_info) -> None:
            self.file.close()

    def fail_with(error: BaseException) -> None:
        def open_(self, mode="r", *args, **kwargs):
            file = real_open(self, mode, *args, **kwargs)
            return FailsMidway(file, error) if "w" in mode else file

        monkeypatch.setattr(Path, "open", open_)

    return fail_with


def write_a_cache_file(path: Path) -> None:
    write_cached(path, "f0", "0" * 64, "1" * 64, CONFIG, [])


def write_a_features_table(path: Path) -> None:
    write_features(path, pd.DataFrame({"frame_id": ["f0"], "area_px": [36]}), {"frames": []})


WRITERS = [write_a_cache_file, write_a_features_table]  # both go through binpick.core.files.write_atomically


@pytest.mark.parametrize("write", WRITERS)
@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EFBIG])  # disk full, file-size limit
def test_a_failed_write_names_the_file_and_leaves_no_temporary_file(
    write, code: int, tmp_path: Path, writes_fail_midway
) -> None:
    path = tmp_path / "out" / "f0.data"
    path.parent.mkdir()
    writes_fail_midway(OSError(code, os.strerror(code)))
    with pytest.raises(OSError, match=os.strerror(code)) as error:
        write(path)
    assert error.value.errno == code and str(path) in str(error.value)
    assert names(path.parent) == []


@pytest.mark.parametrize("write", WRITERS)
def test_an_interrupted_write_leaves_the_old_file_and_no_temporary_file(
    write, tmp_path: Path, writes_fail_midway
) -> None:
    path = tmp_path / "f0.data"
    path.write_bytes(b"old")
    writes_fail_midway(KeyboardInterrupt())
    with pytest.raises(KeyboardInterrupt):
        write(path)
    assert names(tmp_path) == ["f0.data"] and path.read_bytes() == b"old"


def test_leftover_temporary_files_are_removed_first_and_counted(frames, cache: Path, caplog) -> None:
    cache.mkdir(parents=True)
    leftover = cache / ".f1.json.tmp-4242"
    leftover.write_text('{"format": 2, "frame_id": "f1", "rec')  # what a failed write of an older run left
    proposer = CountingProposer()
    first = run(frames, proposer, cache)
    assert first.removed_temporaries == [leftover.name] and first.computed == ["f0", "f1", "f2"]
    assert names(cache) == ["f0.json", "f1.json", "f2.json"]
    assert "1 leftover temporary file" in caplog.text


def test_same_frames_and_proposer_give_the_same_bytes(frames, tmp_path: Path) -> None:
    reordered = dict(reversed(CONFIG.items()))  # the same proposer: its hash ignores key order
    assert config_hash(reordered) == config_hash(CONFIG)
    first, second = tmp_path / "a" / "geometric", tmp_path / "b" / "geometric"
    run(frames, CountingProposer(), first)
    run(frames, CountingProposer(), second, reordered)
    assert names(first) == names(second) == ["f0.json", "f1.json", "f2.json"]
    for name in names(first):
        assert (first / name).read_bytes() == (second / name).read_bytes(), name


@pytest.mark.stage
def test_the_set_aside_folder_is_outside_the_dvc_output_and_ignored_by_git_and_dvc() -> None:
    output = proposals_dir("ds", "geometric")
    kept = set_aside_proposals_dir(output) / "f0.0123456789abcdef.0123456789abcdef.json"
    assert output not in kept.parents and Path("data") in kept.parents
    git = subprocess.run(["git", "check-ignore", "-q", str(kept)], cwd=PROJECT)
    assert git.returncode == 0, f"git does not ignore {kept}"
    dvcignore = pathspec.PathSpec.from_lines("gitignore", (PROJECT / ".dvcignore").read_text().splitlines())
    assert dvcignore.match_file(str(kept)) and not dvcignore.match_file(str(output / "f0.json"))
