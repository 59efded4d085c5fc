"""The Siléane loader on data the tests write, on the shared real frame, and on broken input."""

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from binpick.core.errors import DatasetError
from binpick.data.images import write_png
from binpick.data.mesh import Pose
from binpick.data.sileane import (
    GroundTruthObject,
    SileaneDataset,
    decode_depth,
    encode_depth,
    read_camera_params,
    write_camera_params,
    write_gt_json,
)
from tests.conftest import TINY_H, TINY_W, tiny_camera


def test_reads_what_the_writer_wrote(tiny_sileane: Path) -> None:
    dataset = SileaneDataset(tiny_sileane)
    assert dataset.frame_ids == ["brick_0_000", "brick_0_001"]
    frame = dataset.load("brick_0_000")
    assert frame.rgb.shape == (TINY_H, TINY_W, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth_m.dtype == np.float32
    assert np.isnan(frame.depth_m[0, 0]) and np.isfinite(frame.depth_m[1:, 1:]).all()
    assert frame.depth_m[5, 5] == pytest.approx(0.9, abs=2e-5)
    assert frame.depth_gt_m is not None and np.isfinite(frame.depth_gt_m).all()
    by_id = {i.instance_id: i for i in frame.instances}
    assert sorted(by_id) == [1, 2]  # id 3 is fully hidden (visible fraction 0) and has no pixel
    assert by_id[1].mask.sum() == 8 * 9 and by_id[2].visible_fraction == pytest.approx(0.7)
    assert frame.intrinsics.width == TINY_W and frame.intrinsics.fx == 40.0


def test_depth_encoding_round_trip_and_missing_code() -> None:
    camera = tiny_camera()
    depth = np.array([[0.5, 0.75, 1.5], [np.nan, 0.0, 2.0]])
    codes = encode_depth(depth, camera)
    assert codes.dtype == np.uint16
    assert list(codes[1]) == [65535, 65535, 65535]  # missing, non-positive, beyond clip_end
    assert codes[0, 2] == 65534  # clip_end itself stays a valid depth
    back = decode_depth(codes, camera)
    np.testing.assert_allclose(back[0], depth[0], atol=(1.5 - 0.5) / 65535)
    assert np.isnan(back[1]).all()


def test_single_channel_rgb_and_lowercase_extension(tiny_sileane: Path) -> None:
    gray = np.arange(TINY_H * TINY_W, dtype=np.uint8).reshape(TINY_H, TINY_W)
    (tiny_sileane / "rgb" / "brick_0_001.PNG").unlink()
    cv2.imwrite(str(tiny_sileane / "rgb" / "brick_0_001.png"), gray)
    (tiny_sileane / "depth" / "brick_0_001.PNG").rename(tiny_sileane / "depth" / "brick_0_001.png")
    frame = SileaneDataset(tiny_sileane).load("brick_0_001")
    assert frame.rgb.shape == (TINY_H, TINY_W, 3)
    assert (frame.rgb[:, :, 0] == gray).all() and (frame.rgb[:, :, 2] == gray).all()


def test_camera_params_comments_and_multi_value_lines(tmp_path: Path) -> None:
    path = tmp_path / "camera_params.txt"
    write_camera_params(path, tiny_camera())
    path.write_text("# a comment line\n" + path.read_text().replace("\t", "  ", 3))
    camera = read_camera_params(path)
    assert camera.intrinsics.cx == 15.5 and camera.clip_end_m == 1.5
    np.testing.assert_allclose(camera.location_m, [0, 0, 1])
    np.testing.assert_allclose(camera.camera_to_world.R, np.diag([1.0, -1.0, -1.0]), atol=1e-12)


def test_shared_real_frame(shared_real_frame: Path) -> None:
    dataset = SileaneDataset(shared_real_frame)
    (frame,) = list(dataset)
    assert frame.frame_id == "sileane_real_clutter"
    assert frame.rgb.shape == (1024, 1296, 3) and frame.instances is None
    missing = np.isnan(frame.depth_m).mean()
    assert 0.25 < missing < 0.35
    valid = frame.depth_m[np.isfinite(frame.depth_m)]
    assert valid.min() >= dataset.camera.clip_start_m and valid.max() <= dataset.camera.clip_end_m


# ---- bad input: one clear DatasetError naming the file and the problem ----

def assert_error(path_part: str, problem_part: str, load) -> None:
    with pytest.raises(DatasetError) as info:
        load()
    assert path_part in str(info.value.path), str(info.value)
    assert problem_part in info.value.problem, str(info.value)


def load_all(root: Path) -> list:
    return list(SileaneDataset(root))


def test_missing_depth_for_a_scene(tiny_sileane: Path) -> None:
    (tiny_sileane / "depth" / "brick_0_001.PNG").unlink()
    assert_error("depth/brick_0_001", "no depth image", lambda: load_all(tiny_sileane))


def test_missing_rgb_for_a_scene(tiny_sileane: Path) -> None:
    (tiny_sileane / "rgb" / "brick_0_000.PNG").unlink()
    assert_error("rgb/brick_0_000", "no rgb image", lambda: load_all(tiny_sileane))


def test_rgb_depth_size_mismatch(tiny_sileane: Path) -> None:
    write_png(tiny_sileane / "depth" / "brick_0_000.PNG", np.zeros((TINY_H, TINY_W + 1), np.uint16))
    assert_error("depth/brick_0_000.PNG", "depth is 33x24, rgb brick_0_000.PNG is 32x24", lambda: load_all(tiny_sileane))


def test_rgb_not_the_camera_size(tiny_sileane: Path) -> None:
    write_png(tiny_sileane / "rgb" / "brick_0_000.PNG", np.zeros((TINY_H + 2, TINY_W, 3), np.uint8))
    assert_error("rgb/brick_0_000.PNG", "camera_params.txt says 32x24", lambda: load_all(tiny_sileane))


def test_8_bit_depth(tiny_sileane: Path) -> None:
    write_png(tiny_sileane / "depth" / "brick_0_001.PNG", np.zeros((TINY_H, TINY_W), np.uint8))
    assert_error("depth/brick_0_001.PNG", "8-bit", lambda: load_all(tiny_sileane))


@pytest.mark.parametrize("content", [b"", b"\x89PNG\r\n\x1a\n garbage", None])
def test_corrupt_png(tiny_sileane: Path, content: bytes | None) -> None:
    path = tiny_sileane / "depth" / "brick_0_000.PNG"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2] if content is None else content)  # None: truncated
    assert_error("depth/brick_0_000.PNG", "not a readable PNG", lambda: load_all(tiny_sileane))


def test_segmentation_id_absent_from_gt_json(tiny_sileane: Path) -> None:
    write_gt_json(tiny_sileane / "gt" / "brick_0_000.json",
                  [GroundTruthObject(1, Pose(np.eye(3), np.zeros(3)), 1.0)])
    assert_error("segmentation/brick_0_000.PNG", "id(s) [2] have no entry", lambda: load_all(tiny_sileane))


def test_gt_json_id_absent_from_segmentation(tiny_sileane: Path) -> None:
    objects = [GroundTruthObject(i, Pose(np.eye(3), np.zeros(3)), 0.5) for i in (1, 2, 7)]
    write_gt_json(tiny_sileane / "gt" / "brick_0_001.json", objects)
    assert_error("gt/brick_0_001.json", "id(s) [7] have a visible fraction > 0 but no pixel", lambda: load_all(tiny_sileane))


def test_malformed_gt_json(tiny_sileane: Path) -> None:
    (tiny_sileane / "gt" / "brick_0_001.json").write_text('[{"R": [1, 0], "t": [0, 0, 0]}]')
    assert_error("gt/brick_0_001.json", "malformed ground-truth json", lambda: load_all(tiny_sileane))


def test_camera_params_missing_a_key(tiny_sileane: Path) -> None:
    path = tiny_sileane / "camera_params.txt"
    path.write_text("".join(l + "\n" for l in path.read_text().splitlines() if not l.startswith("clip_end")))
    assert_error("camera_params.txt", "missing key(s): clip_end", lambda: SileaneDataset(tiny_sileane))


def test_camera_params_with_a_non_number(tiny_sileane: Path) -> None:
    path = tiny_sileane / "camera_params.txt"
    path.write_text(path.read_text().replace("fu\t40", "fu\tforty"))
    assert_error("camera_params.txt", "value of 'fu' is not a number", lambda: SileaneDataset(tiny_sileane))


def test_camera_params_with_a_short_line(tiny_sileane: Path) -> None:
    path = tiny_sileane / "camera_params.txt"
    path.write_text(path.read_text().replace("location\t0\t0\t1", "location\t0\t0"))
    assert_error("camera_params.txt", "'location' needs 3 number(s), got 2", lambda: SileaneDataset(tiny_sileane))


def test_empty_dataset_folder(tiny_sileane: Path) -> None:
    for kind in ("rgb", "depth"):
        shutil.rmtree(tiny_sileane / kind)
        (tiny_sileane / kind).mkdir()
    assert_error("rgb", "empty dataset", lambda: SileaneDataset(tiny_sileane))


def test_folder_without_any_image(tmp_path: Path) -> None:
    write_camera_params(tmp_path / "camera_params.txt", tiny_camera())
    assert_error(str(tmp_path), "empty dataset", lambda: SileaneDataset(tmp_path))


def test_dataset_root_that_does_not_exist(tmp_path: Path) -> None:
    assert_error("nowhere", "does not exist", lambda: SileaneDataset(tmp_path / "nowhere"))
