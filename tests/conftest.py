"""Shared fixtures: tiny datasets written by the tests themselves, and the shared real frame."""

import copy
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from binpick.core.compose import compose_conf, params_text, to_config
from binpick.core.config import Config
from binpick.core.frame import Intrinsics
from binpick.data.capture import CaptureIntrinsics, write_intrinsics_json
from binpick.data.images import write_png
from binpick.data.mesh import Pose
from binpick.data.sileane import GroundTruthObject, SileaneCamera, SileaneScene, write_camera_params, write_scene

PROJECT = Path(__file__).resolve().parents[1]
SHARED_REAL_FRAME = PROJECT.parent / "shared" / "fixtures" / "sileane_real_clutter"
TINY_W, TINY_H = 32, 24
THESIS_CONFIGURATIONS = (
    "depth_only",
    "depth_var",
    "depth_var_area",
    "depth_var_area_shape",
    "depth_var_area_shape_border",
    "final",
)  # the thesis's six weight configurations


BIN = Path(sys.executable).parent  # the environment's dvc and python


def run(command: list[str], cwd: Path, venv_on_path: bool = True, timeout: int = 1200) -> subprocess.CompletedProcess:
    """`command` in `cwd`; with `venv_on_path` False the environment is not on PATH (not activated).

    In a copy of the project the copy's own `binpick/` is imported (PYTHONPATH), not the
    environment's editable install of this checkout, so a copy runs exactly its own code.
    """
    path = f"{BIN}{os.pathsep}{os.environ['PATH']}" if venv_on_path else "/usr/bin:/bin"
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")} | {"PATH": path}
    if (Path(cwd) / "binpick").is_dir():
        env["PYTHONPATH"] = str(cwd)
    return subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


def stage(name: str, *overrides: str, cwd: Path) -> subprocess.CompletedProcess:
    """`python stages/<name>.py <overrides>` of this checkout, run in `cwd` as a user runs a stage by hand."""
    return subprocess.run(
        [sys.executable, str(PROJECT / "stages" / f"{name}.py"), *overrides],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
    )


def dvc(*args: str, cwd: Path, venv_on_path: bool = True) -> subprocess.CompletedProcess:
    return run([str(BIN / "dvc"), *args], cwd, venv_on_path)


GIT = ["git", "-c", "user.name=test", "-c", "user.email=test@example.org"]
# The pipeline tier's copy: the default data with 6 scenes (enough for the tune stage's 5 folds),
# one bin-clearing episode per configuration and one scene per cell-shift setting.
SMALL_DEFAULT_DATA = {
    "conf/synth/default.yaml": ("n_scenes: 30", "n_scenes: 6"),
    "conf/episodes/default.yaml": ("scenes: 5", "scenes: 1"),
    "conf/cell_shift/default.yaml": ("scenes: 8", "scenes: 1"),
}


def fresh_clone(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The project's git files (tracked and unignored) committed to a new git repository, the
    environment linked as .venv; the committed dvc.lock is kept as `committed_dvc.lock` beside it."""
    listing = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"], cwd=PROJECT, capture_output=True, text=True
    )
    assert listing.returncode == 0, f"the pipeline tests copy the project's git files: {listing.stderr.strip()}"
    copy = tmp_path_factory.mktemp("clone") / "project"
    for name in listing.stdout.splitlines():
        if (PROJECT / name).is_file():
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(PROJECT / name, copy / name)
    shutil.copy2(copy / "dvc.lock", copy.parent / "committed_dvc.lock")
    assert subprocess.run(["git", "init", "-q"], cwd=copy).returncode == 0
    commit(copy, "clone")
    (copy / ".venv").symlink_to(BIN.parent)
    # The tests restore the files they edit; DVC must not stage the edited versions meanwhile.
    assert dvc("config", "--local", "core.autostage", "false", cwd=copy).returncode == 0
    return copy


def commit(copy: Path, message: str) -> None:
    for command in (["git", "add", "-A"], [*GIT, "commit", "-qm", message]):
        result = subprocess.run(command, cwd=copy, capture_output=True, text=True)
        assert result.returncode == 0, result.stdout + result.stderr


def repro(copy: Path) -> None:
    """`dvc repro` in `copy` with the environment not activated."""
    result = dvc("repro", cwd=copy, venv_on_path=False)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]


@pytest.fixture(scope="session", autouse=True)
def memo_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The store of results computed once (binpick.core.memo) of this test session (each xdist
    worker its own): the tests, and the stages they run, never read or fill the user's."""
    store = tmp_path_factory.mktemp("memo")
    os.environ["BINPICK_CACHE_DIR"] = str(store)
    return store


@pytest.fixture(scope="session")
def full_pipeline_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh clone after `dvc repro` on the whole default data (the `nightly` tier)."""
    copy = fresh_clone(tmp_path_factory)
    repro(copy)
    return copy


@pytest.fixture(scope="session")
def pipeline_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh clone on the small default data (SMALL_DEFAULT_DATA) after `dvc repro`, its
    results committed to the clone's git: for the properties that do not depend on the 30
    scenes (which stages an edit reruns, sweeps, the tables' arithmetic, the guard's mechanism)."""
    copy = fresh_clone(tmp_path_factory)
    for relative, (old, new) in SMALL_DEFAULT_DATA.items():
        text = (copy / relative).read_text()
        assert old in text, relative
        (copy / relative).write_text(text.replace(old, new))
    # as a user composes it after editing conf/ (a fresh clone's config stage takes params.yaml as it is)
    (copy / "params.yaml").write_text(params_text(compose_conf(conf_dir=copy / "conf")))
    repro(copy)
    commit(copy, "the small default data")
    return copy


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Tests on a copy of the whole pipeline are the `pipeline` tier (the `nightly` one on the whole
    default data) and those on a Ray cluster the `stage` tier, from the fixture they use."""
    for item in items:
        fixtures = getattr(item, "fixturenames", ())
        if "pipeline_copy" in fixtures:
            item.add_marker(pytest.mark.pipeline)
        if "full_pipeline_copy" in fixtures:
            item.add_marker(pytest.mark.nightly)
        if "ray_cluster" in fixtures:
            item.add_marker(pytest.mark.stage)


COMPOSED: dict[tuple[str, ...], Config] = {}  # composed(overrides) of this test session


def composed(*overrides: str) -> Config:
    """The project's conf/config.yaml composed with Hydra overrides and checked (the values
    of every config group live there, not in the schema). Composed once per set of overrides
    in a session (Hydra takes 0.2-0.4 s); each call returns a copy of its own to change."""
    if overrides not in COMPOSED:
        COMPOSED[overrides] = to_config(compose_conf(overrides, conf_dir=PROJECT / "conf"))
    return copy.deepcopy(COMPOSED[overrides])


@pytest.fixture
def shared_real_frame() -> Path:
    """The real Siléane frame beside the project (absent in a user's clone: the test skips)."""
    if not (SHARED_REAL_FRAME / "rgb.PNG").is_file():
        pytest.skip(f"shared real frame not found at {SHARED_REAL_FRAME}")
    return SHARED_REAL_FRAME


def tiny_camera() -> SileaneCamera:
    return SileaneCamera(
        Intrinsics(TINY_W, TINY_H, 40.0, 40.0, 15.5, 11.5),
        0.5,
        1.5,
        np.array([0.0, 0.0, 1.0]),
        np.array([0.0, 1.0, 0.0, 0.0]),
    )


def tiny_scene(name: str, rng: np.random.Generator) -> SileaneScene:
    """Two rectangular objects on a floor 1 m away; the top-left pixel has no sensor depth."""
    depth_gt = np.full((TINY_H, TINY_W), 1.0)
    segmentation = np.zeros((TINY_H, TINY_W), dtype=np.uint16)
    segmentation[2:10, 3:12] = 1
    segmentation[12:20, 15:28] = 2
    depth_gt[segmentation == 1] = 0.9
    depth_gt[segmentation == 2] = 0.95
    depth = depth_gt.copy()
    depth[0, 0] = np.nan
    rgb = rng.integers(0, 256, (TINY_H, TINY_W, 3), dtype=np.uint8)
    objects = [
        GroundTruthObject(i, Pose(np.eye(3), np.array([0.0, 0.0, 0.1 * i])), f)
        for i, f in ((1, 1.0), (2, 0.7), (3, 0.0))
    ]
    return SileaneScene(name, rgb, depth, depth_gt, segmentation, objects)


@pytest.fixture
def tiny_sileane(tmp_path: Path) -> Path:
    """A two-scene Siléane dataset folder of 32x24 images."""
    root = tmp_path / "brick"
    root.mkdir()
    rng = np.random.default_rng(0)
    camera = tiny_camera()
    write_camera_params(root / "camera_params.txt", camera)
    for name in ("brick_0_000", "brick_0_001"):
        write_scene(root, tiny_scene(name, rng), camera)
    return root


@pytest.fixture
def tiny_capture(tmp_path: Path) -> Path:
    """A two-frame capture folder (millimetre depth, 0 = no depth), masks for the first frame only."""
    root = tmp_path / "captures"
    root.mkdir()
    write_intrinsics_json(
        root / "intrinsics.json", CaptureIntrinsics(Intrinsics(TINY_W, TINY_H, 40.0, 40.0, 15.5, 11.5), 0.001)
    )
    rng = np.random.default_rng(1)
    for index in range(2):
        name = f"frame_{index:04d}"
        write_png(root / "color" / f"{name}.png", rng.integers(0, 256, (TINY_H, TINY_W, 3), dtype=np.uint8))
        depth_mm = np.full((TINY_H, TINY_W), 800 + index, dtype=np.uint16)
        depth_mm[:3, :3] = 0
        write_png(root / "depth" / f"{name}.png", depth_mm)
    masks = np.zeros((TINY_H, TINY_W), dtype=np.uint8)
    masks[5:10, 5:10] = 3
    write_png(root / "masks" / "frame_0000.png", masks)
    return root
