"""The Siléane loader on data the tests write, on the shared real frame, and on broken input."""

import dataclasses
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from binpick.core.errors import DatasetError
from binpick.data.images import find_by_stem, write_png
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


def test_frame_camera_to_world_is_the_camera_params_pose(tiny_sileane: Path) -> None:
    cos_sin_45 = np.sqrt(0.5)  # (w, x, y, z) = (cos 45°, sin 45°, 0, 0): a quarter turn about x
    camera = dataclasses.replace(
        tiny_camera(), location_m=np.array([0.1, -0.2, 1.0]), rotation_wxyz=np.array([cos_sin_45, cos_sin_45, 0.0, 0.0])
    )
    write_camera_params(tiny_sileane / "camera_params.txt", camera)
    expected = np.array([[1, 0, 0, 0.1], [0, 0, -1, -0.2], [0, 1, 0, 1.0], [0, 0, 0, 1]])  # R_x(90 deg), location
    for frame in SileaneDataset(tiny_sileane):
        assert frame.camera_to_world.shape == (4, 4) and frame.camera_to_world.dtype == np.float64
        np.testing.assert_allclose(frame.camera_to_world, expected, atol=1e-8)  # the file keeps 9 digits
        np.testing.assert_allclose(
            frame.camera_to_world @ [0, 0, 0, 1], [0.1, -0.2, 1.0, 1], atol=1e-12
        )  # origin -> location
        np.testing.assert_allclose(frame.camera_to_world @ [0, 0, 1, 1], [0.1, -1.2, 1.0, 1], atol=1e-8)  # 1 m ahead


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
    assert_error(
        "depth/brick_0_000.PNG", "depth is 33x24, rgb brick_0_000.PNG is 32x24", lambda: load_all(tiny_sileane)
    )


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
    write_gt_json(tiny_sileane / "gt" / "brick_0_000.json", [GroundTruthObject(1, Pose(np.eye(3), np.zeros(3)), 1.0)])
    assert_error("segmentation/brick_0_000.PNG", "id(s) [2] have no entry", lambda: load_all(tiny_sileane))


def test_gt_json_id_absent_from_segmentation(tiny_sileane: Path) -> None:
    objects = [GroundTruthObject(i, Pose(np.eye(3), np.zeros(3)), 0.5) for i in (1, 2, 7)]
    write_gt_json(tiny_sileane / "gt" / "brick_0_001.json", objects)
    assert_error(
        "gt/brick_0_001.json", "id(s) [7] have a visible fraction > 0 but no pixel", lambda: load_all(tiny_sileane)
    )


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


# ---- camera values, text encodings and unreadable files ----


def with_camera_value(root: Path, key: str, value: str) -> None:
    """Replace the value of `key` in the dataset's camera_params.txt."""
    path = root / "camera_params.txt"
    lines = [f"{key}\t{value}" if line.split()[0] == key else line for line in path.read_text().splitlines()]
    path.write_text("\n".join(lines) + "\n")


def deny_reading(monkeypatch: pytest.MonkeyPatch, denied: Path) -> None:
    """Make opening `denied` raise PermissionError (chmod cannot, the tests run as root)."""
    real_open = Path.open

    def open_unless_denied(self: Path, *args, **kwargs):
        if self == denied:
            raise PermissionError(13, "Permission denied", str(self))
        return real_open(self, *args, **kwargs)

    monkeypatch.setattr(Path, "open", open_unless_denied)


@pytest.mark.parametrize(
    ("key", "value", "problem"),
    [
        ("fu", "nan", "fu must be a finite number > 0, got nan"),
        ("fu", "0", "fu must be a finite number > 0, got 0.0"),
        ("fv", "-40", "fv must be a finite number > 0, got -40.0"),
        ("fv", "inf", "fv must be a finite number > 0, got inf"),
        ("cu", "nan", "cu must be a finite number, got nan"),
        ("cv", "-inf", "cv must be a finite number, got -inf"),
        ("width", "0", "width must be a positive integer, got 0.0"),
        ("width", "32.5", "width must be a positive integer, got 32.5"),
        ("height", "-24", "height must be a positive integer, got -24.0"),
        ("height", "nan", "height must be a positive integer, got nan"),
        ("clip_end", "nan", "clip_end must be a finite number, got nan"),
        ("clip_start", "-0.1", "clip_start must be a finite number >= 0, got -0.1"),
        ("clip_start", "nan", "clip_start must be a finite number >= 0, got nan"),
        ("clip_start", "-inf", "clip_start must be a finite number >= 0, got -inf"),
        ("rotation", "0\t0\t0\t0", "'rotation' is not a unit quaternion (w, x, y, z): its norm is 0"),
        ("rotation", "1\t0\t0\t0.1", "'rotation' is not a unit quaternion (w, x, y, z): its norm is 1.00499"),
        ("rotation", "nan\t0\t0\t0", "'rotation' has a value that is not a finite number"),
        ("location", "nan\t0\t1", "'location' has a value that is not a finite number"),
    ],
)
def test_camera_params_value_out_of_range(tiny_sileane: Path, key: str, value: str, problem: str) -> None:
    with_camera_value(tiny_sileane, key, value)
    assert_error("camera_params.txt", problem, lambda: SileaneDataset(tiny_sileane))


def test_camera_params_key_given_twice(tiny_sileane: Path) -> None:
    path = tiny_sileane / "camera_params.txt"
    path.write_text(path.read_text() + "fu\t41\n")
    assert_error(
        "camera_params.txt", "line 11: 'fu' given twice (first on line 3)", lambda: SileaneDataset(tiny_sileane)
    )


def test_frame_above_the_pixel_limit_is_refused_at_opening(tiny_sileane: Path) -> None:
    with_camera_value(tiny_sileane, "width", "4000")
    with_camera_value(tiny_sileane, "height", "3000")
    assert_error(
        "camera_params.txt",
        "image size 4000x3000 (12.0 megapixels) is above the limit of 4.0 megapixels",
        lambda: SileaneDataset(tiny_sileane),
    )


def test_full_hd_frame_is_within_the_pixel_limit(tiny_sileane: Path) -> None:
    with_camera_value(tiny_sileane, "width", "1920")
    with_camera_value(tiny_sileane, "height", "1080")
    for key, value in (("fu", "1400"), ("fv", "1400"), ("cu", "959.5"), ("cv", "539.5")):  # a full-HD camera's
        with_camera_value(tiny_sileane, key, value)
    intrinsics = SileaneDataset(tiny_sileane).camera.intrinsics
    assert (intrinsics.width, intrinsics.height) == (1920, 1080)


@pytest.mark.parametrize("name", ["camera_params.txt", "gt/brick_0_000.json"])
def test_text_file_that_is_not_utf8(tiny_sileane: Path, name: str) -> None:
    path = tiny_sileane / name
    text = path.read_bytes()
    path.write_bytes(text + b"\xff")
    assert_error(name, f"not UTF-8 text (byte 0xff at offset {len(text)})", lambda: load_all(tiny_sileane))


@pytest.mark.parametrize("name", ["camera_params.txt", "gt/brick_0_000.json"])
def test_text_file_that_cannot_be_read(tiny_sileane: Path, name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    deny_reading(monkeypatch, tiny_sileane / name)
    assert_error(name, "no permission to read the file", lambda: load_all(tiny_sileane))


def test_text_files_with_a_utf8_bom_are_read(tiny_sileane: Path) -> None:
    for name in ("camera_params.txt", "gt/brick_0_000.json"):
        path = tiny_sileane / name
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    frame = SileaneDataset(tiny_sileane).load("brick_0_000")
    assert frame.intrinsics.width == TINY_W
    assert {i.instance_id: i.visible_fraction for i in frame.instances} == {1: 1.0, 2: pytest.approx(0.7)}


def test_gt_json_that_is_a_folder(tiny_sileane: Path) -> None:
    path = tiny_sileane / "gt" / "brick_0_000.json"
    path.unlink()
    path.mkdir()
    assert_error("gt/brick_0_000.json", "is a folder, expected a file", lambda: load_all(tiny_sileane))


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        (
            {"occlusion_rate": 5.0},
            "entry 0: occlusion_rate (the visible fraction) must be a finite number in [0, 1], got 5.0",
        ),
        (
            {"occlusion_rate": -0.5},
            "entry 0: occlusion_rate (the visible fraction) must be a finite number in [0, 1], got -0.5",
        ),
        (
            {"occlusion_rate": float("nan")},
            "entry 0: occlusion_rate (the visible fraction) must be a finite number in [0, 1], got nan",
        ),
        (
            {"occlusion_rate": "1"},
            "entry 0: occlusion_rate (the visible fraction) must be a finite number in [0, 1], got '1'",
        ),
        ({"segmentation_id": 1.7}, "entry 0: segmentation_id must be an integer, got 1.7"),
    ],
)
def test_gt_json_value_out_of_range(tiny_sileane: Path, change: dict, problem: str) -> None:
    path = tiny_sileane / "gt" / "brick_0_000.json"
    entries = json.loads(path.read_text())
    entries[0].update(change)
    path.write_text(json.dumps(entries))
    assert_error("gt/brick_0_000.json", problem, lambda: load_all(tiny_sileane))


def test_gt_json_segmentation_id_given_twice(tiny_sileane: Path) -> None:
    path = tiny_sileane / "gt" / "brick_0_000.json"
    entries = json.loads(path.read_text())
    entries[2]["segmentation_id"] = 2  # ids 1, 2, 2: the second entry of id 2 used to win
    path.write_text(json.dumps(entries))
    assert_error(
        "gt/brick_0_000.json", "segmentation_id(s) [2] appear in more than one entry", lambda: load_all(tiny_sileane)
    )


def test_gt_json_key_given_twice(tiny_sileane: Path) -> None:
    path = tiny_sileane / "gt" / "brick_0_000.json"
    path.write_text(path.read_text().replace('"occlusion_rate": 0.7', '"occlusion_rate": 0.7, "occlusion_rate": 0.2'))
    assert_error(
        "gt/brick_0_000.json",
        "key(s) given more than once in a JSON object: occlusion_rate",
        lambda: load_all(tiny_sileane),
    )


def test_scene_name_with_glob_characters_and_mixed_case_extension(tiny_sileane: Path) -> None:
    for kind in ("rgb", "depth", "depth_gt", "segmentation"):
        (tiny_sileane / kind / "brick_0_001.PNG").rename(tiny_sileane / kind / "scene[1].Png")
    (tiny_sileane / "gt" / "brick_0_001.json").rename(tiny_sileane / "gt" / "scene[1].json")
    dataset = SileaneDataset(tiny_sileane)
    assert dataset.frame_ids == ["brick_0_000", "scene[1]"]
    frame = dataset.load("scene[1]")
    assert sorted(i.instance_id for i in frame.instances) == [1, 2]


def test_stem_is_not_a_pattern(tmp_path: Path) -> None:
    write_png(tmp_path / "scene1.png", np.zeros((2, 2), np.uint8))
    assert find_by_stem(tmp_path, "scene?") is None and find_by_stem(tmp_path, "scene*") is None
    assert find_by_stem(tmp_path, "scene1") == tmp_path / "scene1.png"


def test_png_that_cannot_be_read(tiny_sileane: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    denied = tiny_sileane / "depth" / "brick_0_000.PNG"
    real_fromfile = np.fromfile

    def fromfile_unless_denied(file, *args, **kwargs):
        if Path(file) == denied:
            raise PermissionError(13, "Permission denied", str(file))
        return real_fromfile(file, *args, **kwargs)

    monkeypatch.setattr(np, "fromfile", fromfile_unless_denied)
    with pytest.raises(DatasetError, match=r"brick_0_000.PNG: cannot be read \(Permission denied\)"):
        SileaneDataset(tiny_sileane).load("brick_0_000")


def test_two_files_of_one_image_whose_names_differ_in_case_are_refused(tiny_sileane: Path) -> None:
    rgb = tiny_sileane / "rgb" / "brick_0_000.PNG"
    write_png(tiny_sileane / "rgb" / "brick_0_000.png", np.zeros((TINY_H, TINY_W, 3), np.uint8))
    assert rgb.is_file()  # the file system keeps both
    assert_error(
        "rgb/brick_0_000", "two files for one image of 'brick_0_000', keep one", lambda: load_all(tiny_sileane)
    )


def test_a_png_above_the_pixel_limit_is_refused_from_its_header_without_decoding(tmp_path: Path) -> None:
    from binpick.data.checks import MAX_FRAME_PIXELS
    from binpick.data.images import read_png

    path = tmp_path / "huge.png"
    write_png(path, np.zeros((1, 1), np.uint8))
    data = bytearray(path.read_bytes())
    data[16:24] = (20000).to_bytes(4, "big") * 2  # the header says 20000x20000, the data holds one pixel
    path.write_bytes(bytes(data))
    assert 20000 * 20000 > MAX_FRAME_PIXELS
    assert_error("huge.png", "20000x20000 pixels (400.0 megapixels) is above the limit", lambda: read_png(path))
