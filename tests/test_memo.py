"""The store of results computed once: keys by content, a result computed once per key, and a
store that cannot be read or written costs only the computation."""

import dataclasses
import logging
from importlib import metadata
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from binpick.core import code
from binpick.core.code import (
    code_and_libraries_sha256,
    code_sha256,
    distribution_providers,
    installed_metadata_folders,
    library_versions,
)
from binpick.core.memo import Memo, canonical, key_sha256, memo_dir
from binpick.shift.cells import SHIFT_CODE
from binpick.trial.episodes import EPISODE_CODE
from binpick.trial.evaluation import TRIAL_CODE, trial_key
from binpick.trial.suction import SuctionPick, TrialScene, run_trial
from tests.test_trial import BRICK, CFG, DOWN, FLOOR, SIZE, on_floor


@dataclasses.dataclass(frozen=True)
class Part:
    name: str
    values: np.ndarray


def test_keys_are_equal_for_equal_content_and_differ_for_any_other() -> None:
    key = {"a": Part("x", np.arange(3.0)), "b": [1, 2.5, None, "s"], "c": (True, float("nan"))}
    same = {"c": [True, float("nan")], "b": [1, 2.5, None, "s"], "a": Part("x", np.arange(3.0))}
    assert key_sha256(key) == key_sha256(same)  # key order, tuple or list, a fresh but equal array
    for other in (
        {**key, "a": Part("x", np.arange(3.0) + 1e-12)},  # any bit of an array
        {**key, "a": Part("x", np.arange(3.0, dtype=np.float32))},  # its dtype
        {**key, "a": Part("x", np.arange(3.0).reshape(3, 1))},  # its shape
        {**key, "b": [1, 2.5000000000000004, None, "s"]},  # a float's last bit
        {**key, "b": [1, 2.5, None]},
    ):
        assert key_sha256(other) != key_sha256(key)
    table = pd.DataFrame({"frame_id": ["000012", "b"], "f1": [0.5, float("nan")]})
    assert key_sha256(table) == key_sha256(table.copy())
    for other in (table.assign(f1=[0.5, 0.25]), table.rename(columns={"f1": "iou"}), table.astype({"f1": "float32"})):
        assert key_sha256(other) != key_sha256(table)
    with pytest.raises(TypeError, match="not a memo key part: object"):
        key_sha256({"a": object()})


def test_a_result_is_computed_once_per_key(tmp_path: Path) -> None:
    memo, calls = Memo(tmp_path), []

    def compute() -> dict:
        calls.append(1)
        return {"outcome": "success", "lift_mm": 99.5}

    assert (
        memo.get("kind", {"k": 1}, compute)
        == memo.get("kind", {"k": 1}, compute)
        == {"outcome": "success", "lift_mm": 99.5}
    )
    assert len(calls) == 1 and memo.hits["kind"] == 1 and memo.misses["kind"] == 1
    assert Memo(tmp_path).get("kind", {"k": 1}, lambda: pytest.fail("computed again")) == compute()
    assert Memo(tmp_path).get("other kind", {"k": 1}, lambda: "its own") == "its own"  # kinds do not share keys
    assert f"kind: 1 of 2 from {tmp_path}" in memo.summary()


def test_an_unreadable_result_is_computed_again_and_rewritten(tmp_path: Path) -> None:
    memo = Memo(tmp_path)
    memo.get("kind", "key", lambda: [1, 2])
    (stored,) = (tmp_path / "kind").rglob("*.pickle")
    for damage in (b"", b"not a pickle", stored.read_bytes()[:5]):
        stored.write_bytes(damage)
        assert Memo(tmp_path).get("kind", "key", lambda: [1, 2]) == [1, 2]
        assert Memo(tmp_path).get("kind", "key", lambda: pytest.fail("not rewritten")) == [1, 2]


def test_a_store_that_cannot_be_written_warns_once_and_loses_nothing(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    (tmp_path / "a file").write_text("")
    memo = Memo(tmp_path / "a file" / "store")  # no folder can be made there, whoever runs the test
    with caplog.at_level(logging.WARNING):
        assert [memo.get("kind", i, lambda i=i: i * 2) for i in range(3)] == [0, 2, 4]
    assert len([r for r in caplog.records if "not kept" in r.message]) == 1
    assert memo.misses["kind"] == 3 and isinstance(memo.unwritable, OSError)


def test_a_key_part_made_canonical_once_keeps_the_key() -> None:
    part = {
        "scene": TrialScene(BRICK, {1: on_floor(), 2: on_floor(x=0.15)}, FLOOR),
        "table": pd.DataFrame({"a": [1.0, np.nan], "b": ["x", "y"]}),
        "where": (Path("data") / "f.png", np.float32(0.5), None, True),
    }
    once = canonical(part)
    assert canonical(once) == once
    assert key_sha256({"part": once, "n": 1}) == key_sha256({"part": part, "n": 1})
    assert key_sha256({"part": once, "n": 2}) != key_sha256({"part": part, "n": 1})


def test_the_store_lives_where_the_environment_says(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("BINPICK_CACHE_DIR", str(tmp_path / "mine"))
    assert memo_dir() == tmp_path / "mine" and Memo().root == tmp_path / "mine"
    monkeypatch.delenv("BINPICK_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert memo_dir() == tmp_path / "xdg" / "binpick"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert memo_dir() == Path.home() / ".cache" / "binpick"


def test_a_stored_trial_is_the_trial_simulated_again_and_its_key_is_what_decides_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scene = TrialScene(BRICK, {1: on_floor(), 2: on_floor(x=0.15)}, FLOOR)
    pick = SuctionPick(np.array([0.0, 0.0, SIZE[2]]), DOWN, 1)
    code = code_sha256(TRIAL_CODE)
    memo = Memo(tmp_path)
    stored = memo.get("trial", trial_key(scene, pick, CFG, code), lambda: run_trial(scene, pick, CFG))
    again = Memo(tmp_path).get("trial", trial_key(scene, pick, CFG, code), lambda: pytest.fail("simulated again"))
    assert repr(again) == repr(stored) == repr(run_trial(scene, pick, CFG))
    key = key_sha256(trial_key(scene, pick, CFG, code))
    assert key_sha256(trial_key(canonical(scene), pick, CFG, code)) == key  # a scene made canonical once keeps it
    assert key_sha256(trial_key(scene, pick, dataclasses.replace(CFG, figure_frames=9), code)) == key  # the figure's
    raised = dataclasses.replace(FLOOR, heights_m=FLOOR.heights_m + 0.001)
    for other in (
        trial_key(scene, dataclasses.replace(pick, point_m=pick.point_m + [0.001, 0, 0]), CFG, code),
        trial_key(scene, dataclasses.replace(pick, matched_id=2), CFG, code),  # success or wrong_object
        trial_key(scene, pick, dataclasses.replace(CFG, lift_height_mm=80.0), code),
        trial_key(TrialScene(BRICK, {1: on_floor()}, FLOOR), pick, CFG, code),
        trial_key(TrialScene(BRICK, {1: on_floor(), 2: on_floor(x=0.15)}, raised), pick, CFG, code),
    ):
        assert key_sha256(other) != key
    real_read = Path.read_bytes
    for edited, changes in (
        ("binpick/trial/suction.py", True),
        ("binpick/synth/generator.py", True),  # the generator's bin
        ("binpick/report/tables.py", False),
    ):
        monkeypatch.setattr(
            Path, "read_bytes", lambda self, e=edited: real_read(self) + (b"#" if self.as_posix().endswith(e) else b"")
        )
        assert (code_sha256(TRIAL_CODE) != code) == changes, edited


def test_a_library_the_code_loads_is_in_the_key_and_one_it_never_loads_is_not(monkeypatch: pytest.MonkeyPatch) -> None:
    """A pybullet upgrade is a new key for a trial, an episode and a cell-shift frame; torch,
    SAM and Ray (loaded on demand by the SAM backends and the Ray executor, which the proposer's
    identity covers) are in no key, so installing the test extras keeps the store."""
    modules = (TRIAL_CODE, EPISODE_CODE, SHIFT_CODE)
    for module in modules:
        assert {"numpy", "pybullet", "opencv-python-headless"} <= set(library_versions(module)), module
        assert {"torch", "torchvision", "segment-anything", "sam2", "ray"}.isdisjoint(library_versions(module)), module
    before = {m: code_and_libraries_sha256(m) for m in modules}
    real = metadata.distribution

    def upgraded(name: str) -> object:
        found = real(name)
        return SimpleNamespace(version="0.0.1", requires=found.requires) if name == "pybullet" else found

    installed = installed_metadata_folders()
    renamed = [f.replace("pybullet-", "pybullet-0.0.1.") if "/pybullet-" in f else f for f in installed]
    assert renamed != installed  # pip's upgrade renames the metadata folder: a new key of the stored versions
    monkeypatch.setattr(metadata, "distribution", upgraded)
    monkeypatch.setattr(code, "installed_metadata_folders", lambda: renamed)
    for cached in (library_versions, code_and_libraries_sha256):
        cached.cache_clear()
    try:
        assert all(code_and_libraries_sha256(m) != before[m] for m in modules)
    finally:
        monkeypatch.undo()
        for cached in (library_versions, code_and_libraries_sha256):
            cached.cache_clear()
    assert {m: code_and_libraries_sha256(m) for m in modules} == before


def test_import_statements_are_parsed_once_per_content_and_again_after_an_edit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What a closure is made of comes from the store while a module's bytes hold; an edit is parsed afresh."""
    monkeypatch.setenv("BINPICK_CACHE_DIR", str(tmp_path))
    module = "binpick/trial/episodes.py"
    parsed = code.parsed_import_statements((code.PROJECT / module).read_bytes(), module)
    assert any(s.is_from and s.module == "binpick.core.memo" and not s.in_function for s in parsed)
    code.every_import_statement.cache_clear()
    code.code_store.cache_clear()
    try:
        assert code.every_import_statement(module) == parsed and (tmp_path / "import_statements").is_dir()
        with monkeypatch.context() as patched:
            patched.setattr(code, "parsed_import_statements", lambda *_: pytest.fail("parsed a stored module"))
            code.every_import_statement.cache_clear()
            assert code.every_import_statement(module) == parsed
        real_read, edit = Path.read_bytes, b"\ndef later():\n    import binpick.report.tables\n"
        monkeypatch.setattr(
            Path, "read_bytes", lambda f: real_read(f) + (edit if f.as_posix().endswith(module) else b"")
        )
        code.every_import_statement.cache_clear()
        assert code.every_import_statement(module)[-1] == code.ImportStatement(
            False, None, 0, ("binpick.report.tables",), True
        )
        assert "binpick/report/tables.py" in code.module_imports.__wrapped__(module)
        assert "binpick/report/tables.py" not in code.module_imports.__wrapped__(module, in_functions=False)
    finally:
        code.every_import_statement.cache_clear()
        code.code_store.cache_clear()


def test_the_store_and_its_keys_are_not_the_code_of_a_result(monkeypatch: pytest.MonkeyPatch) -> None:
    """An edit of the store or of the key code (binpick/core/memo.py, code.py) keeps every stored
    episode and cell-shift result; an edit of the code that computes them does not."""
    modules = (EPISODE_CODE, SHIFT_CODE)
    before = {m: code_and_libraries_sha256(m) for m in modules}
    real_read = Path.read_bytes
    for edited, changes in (
        ("binpick/core/memo.py", False),
        ("binpick/core/code.py", False),
        ("binpick/trial/suction.py", True),  # the physics trial, which both run
    ):
        monkeypatch.setattr(
            Path, "read_bytes", lambda self, e=edited: real_read(self) + (b"#" if self.as_posix().endswith(e) else b"")
        )
        code_and_libraries_sha256.cache_clear()
        assert {m: code_and_libraries_sha256(m) != before[m] for m in modules} == dict.fromkeys(modules, changes)
    monkeypatch.undo()
    code_and_libraries_sha256.cache_clear()


def test_which_distribution_provides_a_module_is_read_once_per_installed_set(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The name-to-distribution map (every distribution's file list, 0.3-0.5 s) comes from the store
    while the installed distributions stay, and is read again when one is installed or removed."""
    monkeypatch.setenv("BINPICK_CACHE_DIR", str(tmp_path))
    code.code_store.cache_clear()  # the store of this test's folder
    distribution_providers.cache_clear()
    first = distribution_providers()
    assert first == metadata.packages_distributions() and "opencv-python-headless" in first["cv2"]
    monkeypatch.setattr(metadata, "packages_distributions", lambda: pytest.fail("read again"))
    distribution_providers.cache_clear()
    assert distribution_providers() == first
    folders = installed_metadata_folders()
    monkeypatch.setattr(code, "installed_metadata_folders", lambda: [*folders, "/site-packages/new-1.0.dist-info"])
    monkeypatch.setattr(metadata, "packages_distributions", lambda: {"new": ["new"]})
    distribution_providers.cache_clear()
    assert distribution_providers() == {"new": ["new"]}
    monkeypatch.undo()
    code.code_store.cache_clear()
    distribution_providers.cache_clear()
