"""The per-frame proposal cache and the masks stage's loop: reuse, recompute, corrupt files, atomic writes."""

import json
from pathlib import Path

import numpy as np
import pytest

from binpick.core.frame import Frame, Intrinsics
from binpick.proposals.cache import cache_path, config_hash, frame_content_hash, load_cached
from binpick.proposals.runner import propose_dataset
from binpick.proposals.records import MaskRecord, make_record

H, W = 24, 32


def make_frame(frame_id: str, value: int) -> Frame:
    rgb = np.full((H, W, 3), value, dtype=np.uint8)
    depth = np.full((H, W), 1.0, dtype=np.float32)
    return Frame(frame_id, rgb, depth, Intrinsics(W, H, 40.0, 40.0, 15.5, 11.5), None, Path(frame_id))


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


def run(frames: dict[str, Frame], proposer: CountingProposer, cache: Path, config: dict | None = None):
    return propose_dataset(sorted(frames), frames.__getitem__, proposer, config or {"backend": "geometric", "k": 1}, cache)


def test_second_run_reuses_everything(frames, tmp_path: Path) -> None:
    proposer = CountingProposer()
    first = run(frames, proposer, tmp_path)
    second = run(frames, proposer, tmp_path)
    assert first.computed == ["f0", "f1", "f2"] and second.reused == ["f0", "f1", "f2"]
    assert proposer.calls == ["f0", "f1", "f2"]
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary file left behind


def test_changed_proposer_config_recomputes(frames, tmp_path: Path) -> None:
    proposer = CountingProposer()
    run(frames, proposer, tmp_path)
    again = run(frames, proposer, tmp_path, {"backend": "geometric", "k": 2})
    assert again.computed == ["f0", "f1", "f2"] and len(proposer.calls) == 6


def test_changed_frame_content_recomputes_only_that_frame(frames, tmp_path: Path) -> None:
    proposer = CountingProposer()
    run(frames, proposer, tmp_path)
    frames["f1"] = make_frame("f1", 99)
    again = run(frames, proposer, tmp_path)
    assert again.computed == ["f1"] and again.reused == ["f0", "f2"]


def test_empty_record_list_is_a_valid_cached_result(frames, tmp_path: Path) -> None:
    proposer = CountingProposer(empty=True)
    run(frames, proposer, tmp_path)
    again = run(frames, proposer, tmp_path)
    assert again.reused == ["f0", "f1", "f2"] and len(proposer.calls) == 3
    assert json.loads(cache_path(tmp_path, "f0").read_text())["records"] == []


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
def test_corrupt_cache_file_is_detected_recomputed_and_reported(frames, tmp_path: Path, damage, caplog) -> None:
    proposer = CountingProposer()
    run(frames, proposer, tmp_path)
    path = cache_path(tmp_path, "f2")
    path.write_text(damage(path.read_text()))
    again = run(frames, proposer, tmp_path)
    assert again.corrupt_recomputed == ["f2"] and again.computed == ["f2"]
    assert "f2.json: corrupt proposal cache" in caplog.text
    frame = frames["f2"]
    cached = load_cached(path, frame_content_hash(frame), config_hash({"backend": "geometric", "k": 1}), frame.shape)
    assert cached is not None and len(cached.records) == 1  # repaired


def test_frames_gone_from_the_dataset_are_removed(frames, tmp_path: Path) -> None:
    run(frames, CountingProposer(), tmp_path)
    del frames["f0"]
    again = run(frames, CountingProposer(), tmp_path)
    assert again.removed_stale == ["f0"] and not cache_path(tmp_path, "f0").exists()


def test_interrupted_run_keeps_finished_frames(frames, tmp_path: Path) -> None:
    class Interrupted(CountingProposer):
        def __call__(self, frame: Frame) -> list[MaskRecord]:
            if frame.frame_id == "f2":
                raise KeyboardInterrupt
            return super().__call__(frame)

    with pytest.raises(KeyboardInterrupt):
        run(frames, Interrupted(), tmp_path)
    proposer = CountingProposer()
    resumed = run(frames, proposer, tmp_path)
    assert resumed.reused == ["f0", "f1"] and proposer.calls == ["f2"]
