"""Shared fixtures: tiny datasets written by the tests themselves, and the shared real frame."""

from pathlib import Path

import numpy as np
import pytest

from binpick.data.capture import CaptureIntrinsics, write_intrinsics_json
from binpick.core.frame import Intrinsics
from binpick.data.images import write_png
from binpick.data.mesh import Pose
from binpick.data.sileane import GroundTruthObject, SileaneCamera, SileaneScene, write_camera_params, write_scene

SHARED_REAL_FRAME = Path(__file__).resolve().parents[2] / "shared" / "fixtures" / "sileane_real_clutter"
TINY_W, TINY_H = 32, 24


@pytest.fixture
def shared_real_frame() -> Path:
    """The real Siléane frame beside the project (absent in a user's clone: the test skips)."""
    if not (SHARED_REAL_FRAME / "rgb.PNG").is_file():
        pytest.skip(f"shared real frame not found at {SHARED_REAL_FRAME}")
    return SHARED_REAL_FRAME


def tiny_camera() -> SileaneCamera:
    return SileaneCamera(Intrinsics(TINY_W, TINY_H, 40.0, 40.0, 15.5, 11.5), 0.5, 1.5,
                         np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0, 0.0]))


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
    objects = [GroundTruthObject(i, Pose(np.eye(3), np.array([0.0, 0.0, 0.1 * i])), f)
               for i, f in ((1, 1.0), (2, 0.7), (3, 0.0))]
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
    write_intrinsics_json(root / "intrinsics.json",
                          CaptureIntrinsics(Intrinsics(TINY_W, TINY_H, 40.0, 40.0, 15.5, 11.5), 0.001))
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
