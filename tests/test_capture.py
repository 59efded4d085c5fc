"""The capture loader (RealSense-style folders, lens distortion included), the shared real captures,
and the capture script's missing-package error."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from binpick.core.errors import DatasetError
from binpick.core.frame import Intrinsics
from binpick.data.capture import (
    CaptureDataset,
    CaptureIntrinsics,
    extrinsics_beside,
    read_capture_frame,
    write_intrinsics_json,
)
from binpick.data.images import read_png, write_png
from binpick.hardware.realsense import main as realsense_main
from tests.conftest import PROJECT, TINY_H, TINY_W
from tests.test_sileane import assert_error, deny_reading


def test_reads_what_the_test_wrote(tiny_capture: Path) -> None:
    dataset = CaptureDataset(tiny_capture)
    assert dataset.frame_ids == ["frame_0000", "frame_0001"]
    first, second = list(dataset)
    assert first.rgb.shape == (TINY_H, TINY_W, 3) and first.rgb.dtype == np.uint8
    assert first.depth_m[10, 10] == pytest.approx(0.800) and second.depth_m[10, 10] == pytest.approx(0.801)
    assert np.isnan(first.depth_m[:3, :3]).all() and np.isfinite(first.depth_m[3:, 3:]).all()
    (instance,) = first.instances
    assert instance.instance_id == 3 and instance.mask.sum() == 25 and instance.visible_fraction is None
    assert second.instances is None  # no mask file: no ground truth, not "no object"


def test_masks_on_depth_only_leave_the_pixels_without_depth_undefined(tiny_capture: Path) -> None:
    """Masks made on point clouds: the pixels without depth (the 3x3 corner) belong to no instance
    and are void to the metrics; an instance with no pixel of depth is dropped."""
    from binpick.core.evaluation import frame_pair_metrics
    from binpick.core.rle import encode_mask

    masks = np.zeros((TINY_H, TINY_W), dtype=np.uint8)
    masks[0:10, 0:10], masks[0:2, 0:2] = 3, 4  # object 3 overlaps the corner without depth; object 4 lies in it
    write_png(tiny_capture / "masks" / "frame_0000.png", masks)
    plain = CaptureDataset(tiny_capture).load("frame_0000")
    on_depth = CaptureDataset(tiny_capture, masks_on_depth_only=True).load("frame_0000")
    assert plain.ground_truth_defined is None and [i.mask.sum() for i in plain.instances] == [96, 4]
    assert (on_depth.ground_truth_defined == np.isfinite(on_depth.depth_m)).all()
    (instance,) = on_depth.instances
    assert instance.instance_id == 3 and instance.mask.sum() == 91 and not instance.mask[:3, :3].any()
    square = np.zeros((TINY_H, TINY_W), bool)
    square[0:10, 0:10] = True  # the object as the image shows it, corner included
    void = frame_pair_metrics([encode_mask(square)], np.array([100]), on_depth.instances, on_depth.ground_truth_defined)
    strict = frame_pair_metrics([encode_mask(square)], np.array([100]), on_depth.instances, None)
    assert void.iou[0, 0] == pytest.approx(1.0) and strict.iou[0, 0] == pytest.approx(0.91)
    assert void.precision[0, 0] == pytest.approx(1.0) and strict.recall[0, 0] == pytest.approx(1.0)


def test_color_is_converted_from_bgr(tiny_capture: Path) -> None:
    rgb = np.zeros((TINY_H, TINY_W, 3), np.uint8)
    rgb[..., 0] = 200  # red
    write_png(tiny_capture / "color" / "frame_0001.png", rgb)  # write_png takes RGB, stores BGR
    frame = CaptureDataset(tiny_capture).load("frame_0001")
    assert (frame.rgb[..., 0] == 200).all() and (frame.rgb[..., 2] == 0).all()


def test_16_bit_color_is_scaled_to_8_bits(tiny_capture: Path) -> None:
    """A 16-bit colour capture (refused before) reads as its 8-bit image: value / 257, rounded."""
    rgb16 = np.full((TINY_H, TINY_W, 3), 100 * 257, np.uint16)
    rgb16[..., 0] = 200 * 257  # red: the channel order is kept
    rgb16[0, 0, 1] += 128  # 128 / 257 < 0.5: still 100
    rgb16[0, 1, 1] += 129  # 101
    rgb16[0, 2, 1] = 65535  # 255
    write_png(tiny_capture / "color" / "frame_0001.png", rgb16)
    assert read_png(tiny_capture / "color" / "frame_0001.png").dtype == np.uint16
    rgb = CaptureDataset(tiny_capture).load("frame_0001").rgb
    assert rgb.dtype == np.uint8 and (rgb[..., 0] == 200).all() and (rgb[..., 2] == 100).all()
    assert rgb[0, :3, 1].tolist() == [100, 101, 255] and (rgb[1:, :, 1] == 100).all()


def test_missing_depth(tiny_capture: Path) -> None:
    (tiny_capture / "depth" / "frame_0001.png").unlink()
    assert_error("depth/frame_0001.png", "no depth image", lambda: list(CaptureDataset(tiny_capture)))


def test_missing_color(tiny_capture: Path) -> None:
    (tiny_capture / "color" / "frame_0000.png").unlink()
    assert_error("color/frame_0000.png", "no color image", lambda: list(CaptureDataset(tiny_capture)))


def test_size_mismatch(tiny_capture: Path) -> None:
    write_png(tiny_capture / "depth" / "frame_0000.png", np.zeros((TINY_H - 1, TINY_W), np.uint16))
    assert_error("depth/frame_0000.png", "depth is 32x23", lambda: list(CaptureDataset(tiny_capture)))


def test_8_bit_depth(tiny_capture: Path) -> None:
    write_png(tiny_capture / "depth" / "frame_0000.png", np.zeros((TINY_H, TINY_W), np.uint8))
    assert_error("depth/frame_0000.png", "8-bit", lambda: list(CaptureDataset(tiny_capture)))


def test_corrupt_png(tiny_capture: Path) -> None:
    (tiny_capture / "color" / "frame_0001.png").write_bytes(b"not a png")
    assert_error("color/frame_0001.png", "not a readable PNG", lambda: list(CaptureDataset(tiny_capture)))


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        ({"width": 32, "height": 24, "fx": 40, "fy": 40, "cx": 15.5, "cy": 11.5}, "missing key(s): depth_scale"),
        (
            {"width": 32, "height": 24, "fx": "forty", "fy": 40, "cx": 15.5, "cy": 11.5, "depth_scale": 0.001},
            "value(s) of fx are not numbers",
        ),
        (
            {"width": 32, "height": 24, "fx": 40, "fy": 40, "cx": 15.5, "cy": 11.5, "depth_scale": 0},
            "depth_scale must be a depth unit from 1e-06 to 0.01 m, got 0",
        ),
        ([1, 2], "expected a JSON object"),
    ],
)
def test_bad_intrinsics(tiny_capture: Path, content, problem: str) -> None:
    (tiny_capture / "intrinsics.json").write_text(json.dumps(content))
    assert_error("intrinsics.json", problem, lambda: CaptureDataset(tiny_capture))


GOOD_INTRINSICS = {"width": 32, "height": 24, "fx": 40.0, "fy": 40.0, "cx": 15.5, "cy": 11.5, "depth_scale": 0.001}


@pytest.mark.parametrize(
    ("key", "value", "problem"),
    [
        ("fx", float("nan"), "fx must be a finite number > 0, got nan"),
        ("fx", 0, "fx must be a finite number > 0, got 0"),
        ("fy", -40.0, "fy must be a finite number > 0, got -40.0"),
        ("fy", float("inf"), "fy must be a finite number > 0, got inf"),
        ("cx", float("nan"), "cx must be a finite number, got nan"),
        ("cy", float("-inf"), "cy must be a finite number, got -inf"),
        ("width", 0, "width must be a positive integer, got 0"),
        ("width", 32.5, "width must be a positive integer, got 32.5"),
        ("height", -24, "height must be a positive integer, got -24"),
        ("depth_scale", float("nan"), "depth_scale must be a depth unit from 1e-06 to 0.01 m, got nan"),
        ("depth_scale", float("inf"), "depth_scale must be a depth unit from 1e-06 to 0.01 m, got inf"),
        ("depth_scale", -0.001, "depth_scale must be a depth unit from 1e-06 to 0.01 m, got -0.001"),
        # accepted before, and every depth after them wrong
        ("depth_scale", 1e-30, "depth_scale must be a depth unit from 1e-06 to 0.01 m, got 1e-30"),
        ("depth_scale", 1.0, "depth_scale must be a depth unit from 1e-06 to 0.01 m, got 1.0"),  # metres per code
        ("fx", 1e308, "fx = 1e+308 px gives a field of view of"),
        ("fy", 0.5, "fy = 0.5 px gives a field of view of 175 degrees over 24 px"),
        ("cx", -5000.0, "cx = -5000 px: the principal point lies outside the image (0 to 32 px)"),
        ("cy", 24.5, "cy = 24.5 px: the principal point lies outside the image (0 to 24 px)"),
    ],
)
def test_intrinsics_value_out_of_range(tiny_capture: Path, key: str, value: float, problem: str) -> None:
    (tiny_capture / "intrinsics.json").write_text(json.dumps(GOOD_INTRINSICS | {key: value}))  # NaN, Infinity literals
    assert_error("intrinsics.json", problem, lambda: CaptureDataset(tiny_capture))


def test_intrinsics_key_given_twice(tiny_capture: Path) -> None:
    text = json.dumps(GOOD_INTRINSICS)
    (tiny_capture / "intrinsics.json").write_text(text.replace('"fx": 40.0', '"fx": 40.0, "fx": 400.0'))
    assert_error(
        "intrinsics.json", "key(s) given more than once in a JSON object: fx", lambda: CaptureDataset(tiny_capture)
    )


def test_frame_above_the_pixel_limit_is_refused_at_opening(tiny_capture: Path) -> None:
    (tiny_capture / "intrinsics.json").write_text(json.dumps(GOOD_INTRINSICS | {"width": 4000, "height": 3000}))
    assert_error(
        "intrinsics.json",
        "image size 4000x3000 (12.0 megapixels) is above the limit of 4.0 megapixels",
        lambda: CaptureDataset(tiny_capture),
    )


def test_intrinsics_with_a_utf8_bom_are_read(tiny_capture: Path) -> None:
    path = tiny_capture / "intrinsics.json"
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert CaptureDataset(tiny_capture).capture.intrinsics.width == TINY_W


def test_intrinsics_not_utf8(tiny_capture: Path) -> None:
    path = tiny_capture / "intrinsics.json"
    path.write_bytes(json.dumps(GOOD_INTRINSICS | {"camera": "caf\xe9"}, ensure_ascii=False).encode("latin-1"))
    offset = path.read_bytes().index(b"\xe9")
    assert_error(
        "intrinsics.json", f"not UTF-8 text (byte 0xe9 at offset {offset})", lambda: CaptureDataset(tiny_capture)
    )


def test_intrinsics_that_cannot_be_read(tiny_capture: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    deny_reading(monkeypatch, tiny_capture / "intrinsics.json")
    assert_error("intrinsics.json", "no permission to read the file", lambda: CaptureDataset(tiny_capture))


def test_intrinsics_not_json(tiny_capture: Path) -> None:
    (tiny_capture / "intrinsics.json").write_text("{width: 640")
    assert_error("intrinsics.json", "not valid JSON", lambda: CaptureDataset(tiny_capture))


COS, SIN = np.cos(np.radians(30)), np.sin(np.radians(30))
GOOD_EXTRINSICS = [[COS, -SIN, 0.0, 0.1], [SIN, COS, 0.0, -0.05], [0.0, 0.0, 1.0, 0.9], [0, 0, 0, 1]]  # 30 deg about z


def test_frames_have_no_camera_pose_without_extrinsics(tiny_capture: Path) -> None:
    assert [frame.camera_to_world for frame in CaptureDataset(tiny_capture)] == [None, None]


def test_extrinsics_json_is_every_frames_camera_to_world(tiny_capture: Path) -> None:
    (tiny_capture / "extrinsics.json").write_text(json.dumps({"camera_to_world": GOOD_EXTRINSICS}))
    for frame in CaptureDataset(tiny_capture):
        assert frame.camera_to_world.dtype == np.float64
        np.testing.assert_array_equal(frame.camera_to_world, GOOD_EXTRINSICS)
        assert not frame.camera_to_world.flags.writeable  # one array, shared by the frames


def test_loose_files_take_the_extrinsics_beside_their_intrinsics_as_the_folder_does(tiny_capture: Path) -> None:
    (tiny_capture / "extrinsics.json").write_text(json.dumps({"camera_to_world": GOOD_EXTRINSICS}))
    folder = CaptureDataset(tiny_capture).load("frame_0000")
    beside = extrinsics_beside(tiny_capture / "intrinsics.json")
    assert beside == tiny_capture / "extrinsics.json"
    files = [tiny_capture / "color" / "frame_0000.png", tiny_capture / "depth" / "frame_0000.png"]
    loose = read_capture_frame(*files, tiny_capture / "intrinsics.json", beside)
    np.testing.assert_array_equal(loose.camera_to_world, folder.camera_to_world)
    (tiny_capture / "extrinsics.json").unlink()
    assert extrinsics_beside(tiny_capture / "intrinsics.json") is None


def with_entry(rows: list[list[float]], row: int, column: int, value: object) -> list[list[object]]:
    return [[value if (i, j) == (row, column) else v for j, v in enumerate(r)] for i, r in enumerate(rows)]


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (
            {"camera_to_world": with_entry(GOOD_EXTRINSICS, 0, 0, 2 * COS)},
            "3x3 block of camera_to_world is not a rotation",
        ),
        ({"camera_to_world": with_entry(GOOD_EXTRINSICS, 2, 2, -1.0)}, "is a reflection (determinant -1)"),
        ({"camera_to_world": with_entry(GOOD_EXTRINSICS, 3, 2, 0.5)}, "last row of camera_to_world must be 0 0 0 1"),
        ({"camera_to_world": with_entry(GOOD_EXTRINSICS, 3, 3, 2.0)}, "last row of camera_to_world must be 0 0 0 1"),
        ({"camera_to_world": with_entry(GOOD_EXTRINSICS, 1, 3, float("nan"))}, "holds a value that is not finite"),
        ({"camera_to_world": with_entry(GOOD_EXTRINSICS, 0, 3, float("inf"))}, "holds a value that is not finite"),
        ({"camera_to_world": with_entry(GOOD_EXTRINSICS, 0, 3, "0.1")}, "holds a value that is not a number"),
        ({"camera_to_world": with_entry(GOOD_EXTRINSICS, 0, 3, True)}, "holds a value that is not a number"),
        ({"camera_to_world": GOOD_EXTRINSICS[:3]}, "camera_to_world must be a 4x4 list of lists"),
        ({"camera_to_world": [r[:3] for r in GOOD_EXTRINSICS]}, "camera_to_world must be a 4x4 list of lists"),
        ({"camera_to_world": sum(GOOD_EXTRINSICS, [])}, "camera_to_world must be a 4x4 list of lists"),
        ({"R": GOOD_EXTRINSICS}, "expected a JSON object with the key camera_to_world"),
    ],
    ids=[
        "scaled",
        "reflection",
        "last_row",
        "last_entry",
        "nan",
        "inf",
        "string",
        "bool",
        "3_rows",
        "3_columns",
        "flat_16",
        "no_key",
    ],
)
def test_bad_extrinsics_give_a_dataset_error_naming_the_file(tiny_capture: Path, content: dict, problem: str) -> None:
    (tiny_capture / "extrinsics.json").write_text(json.dumps(content))  # NaN, Infinity literals
    assert_error("extrinsics.json", problem, lambda: CaptureDataset(tiny_capture))


def test_extrinsics_not_json(tiny_capture: Path) -> None:
    (tiny_capture / "extrinsics.json").write_text('{"camera_to_world": [[1, 0')
    assert_error("extrinsics.json", "not valid JSON", lambda: CaptureDataset(tiny_capture))


def test_empty_capture_folder(tmp_path: Path, tiny_capture: Path) -> None:
    for kind in ("color", "depth"):
        for path in (tiny_capture / kind).iterdir():
            path.unlink()
    assert_error("color", "empty dataset", lambda: CaptureDataset(tiny_capture))


def test_root_that_does_not_exist(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="does not exist"):
        CaptureDataset(tmp_path / "nowhere")


def test_capture_script_without_pyrealsense2(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    try:
        import pyrealsense2  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("pyrealsense2 is installed: the missing-package message cannot be shown")
    with pytest.raises(SystemExit) as info:
        realsense_main(["--out", str(tmp_path / "out"), "--frames", "1"])
    assert info.value.code == 2
    assert "pyrealsense2 is not installed" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


# ---- lens distortion: recorded in intrinsics.json, undone by the loader ----

LENS = Intrinsics(160, 120, 120.0, 120.0, 79.5, 59.5)
LENS_COEFFS = (0.2, -0.08, 0.002, -0.003, 0.02)  # k1, k2, p1, p2, k3: the corner points move 5 pixels
# Points on the plane z = 1 m seen by the lens: a 5 x 4 grid over the image (camera frame, metres).
GRID = np.array([[x, y, 1.0] for y in np.linspace(-0.35, 0.35, 4) for x in np.linspace(-0.5, 0.5, 5)])
SQUARE_PX = 2  # half size of each point's square in the depth and mask images


def write_distorted_capture(root: Path, model: str, coeffs: tuple[float, ...]) -> np.ndarray:
    """A capture of GRID through the lens: a Gaussian spot per point (red channel), a 600 mm
    square per point on an 800 mm background with a corner of no depth, and each square as
    an instance; the points' distorted pixel positions (N, 2), from cv2.projectPoints."""
    matrix = np.array([[LENS.fx, 0, LENS.cx], [0, LENS.fy, LENS.cy], [0, 0, 1]])
    distorted = cv2.projectPoints(GRID, np.zeros(3), np.zeros(3), matrix, np.array(coeffs))[0].reshape(-1, 2)
    v, u = np.mgrid[0 : LENS.height, 0 : LENS.width]
    red = sum(np.exp(-((u - pu) ** 2 + (v - pv) ** 2) / (2 * 1.5**2)) for pu, pv in distorted)
    rgb = np.zeros((LENS.height, LENS.width, 3), np.uint8)
    rgb[..., 0] = np.clip(np.rint(255 * red), 0, 255)
    depth_mm = np.full((LENS.height, LENS.width), 800, np.uint16)
    depth_mm[:8, :8] = 0
    ids = np.zeros((LENS.height, LENS.width), np.uint16)
    for index, (pu, pv) in enumerate(np.rint(distorted).astype(int)):
        square = (slice(pv - SQUARE_PX, pv + SQUARE_PX + 1), slice(pu - SQUARE_PX, pu + SQUARE_PX + 1))
        depth_mm[square], ids[square] = 600, index + 1
    root.mkdir()
    write_intrinsics_json(root / "intrinsics.json", CaptureIntrinsics(LENS, 0.001, model, coeffs))
    write_png(root / "color" / "frame_0000.png", rgb)
    write_png(root / "depth" / "frame_0000.png", depth_mm)
    write_png(root / "masks" / "frame_0000.png", ids)
    return distorted


def centroid(weights: np.ndarray, near_uv: np.ndarray, radius: int = 6) -> np.ndarray:
    """The weighted centroid (u, v) of `weights` (H, W) in the window of `radius` pixels around `near_uv`."""
    u0, v0 = np.rint(near_uv).astype(int) - radius
    window = weights[v0 : v0 + 2 * radius + 1, u0 : u0 + 2 * radius + 1].astype(np.float64)
    v, u = np.mgrid[0 : window.shape[0], 0 : window.shape[1]]
    return np.array([(u * window).sum(), (v * window).sum()]) / window.sum() + [u0, v0]


def test_undistorted_points_land_where_the_pinhole_model_puts_them(tmp_path: Path) -> None:
    distorted = write_distorted_capture(tmp_path / "lens", "brown_conrady", LENS_COEFFS)
    frame = CaptureDataset(tmp_path / "lens").load("frame_0000")
    pinhole = frame.intrinsics.project(GRID)
    assert frame.intrinsics == LENS and np.linalg.norm(distorted - pinhole, axis=1).max() > 3.5  # the lens moves them
    for index, uv in enumerate(pinhole):
        assert np.linalg.norm(centroid(frame.rgb[..., 0], uv) - uv) < 0.5  # colour: bilinear
        assert np.linalg.norm(centroid(frame.depth_m == np.float32(0.6), uv) - uv) < 1.0  # depth: nearest
        (instance,) = [i for i in frame.instances if i.instance_id == index + 1]
        assert np.linalg.norm(centroid(instance.mask, uv) - uv) < 1.0
    assert set(np.unique(frame.depth_m[np.isfinite(frame.depth_m)])) == {
        np.float32(0.6),
        np.float32(0.8),
    }  # none invented
    assert np.isnan(frame.depth_m[:6, :6]).all()  # no depth stays no depth
    assert np.isnan(frame.depth_m[-1, -1]) and (frame.rgb[-1, -1] == 0).all()  # the corner sees beyond the image


def test_without_a_distortion_the_images_are_taken_as_they_are(tmp_path: Path) -> None:
    """Zero coefficients (as RealSense colour streams report them, under any model) and model none change nothing."""
    distorted = write_distorted_capture(tmp_path / "lens", "brown_conrady", LENS_COEFFS)
    raw = read_png(tmp_path / "lens" / "color" / "frame_0000.png")[..., ::-1]  # BGR on disk
    for model, coeffs in (("inverse_brown_conrady", (0.0,) * 5), ("none", ())):
        write_intrinsics_json(tmp_path / "lens" / "intrinsics.json", CaptureIntrinsics(LENS, 0.001, model, coeffs))
        frame = CaptureDataset(tmp_path / "lens").load("frame_0000")
        np.testing.assert_array_equal(frame.rgb, raw)
        assert np.linalg.norm(centroid(frame.rgb[..., 0], distorted[0]) - distorted[0]) < 0.5
    assert "model" not in json.loads((tmp_path / "lens" / "intrinsics.json").read_text())  # none is not written


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        (
            {"model": "brown_conrady", "coeffs": [0.1, 0.0, 0.0, 0.0]},
            "coeffs of model brown_conrady must be 5 numbers (k1, k2, p1, p2, k3), got 4",
        ),
        (
            {"model": "rational_polynomial", "coeffs": [0.1, 0, 0, 0, 0]},
            "coeffs of model rational_polynomial must be 8",
        ),
        ({"coeffs": [0.1, 0, 0, 0, 0]}, "coeffs given without model"),
        ({"model": "brown_conrady", "coeffs": [0.1, "0", 0, 0, 0]}, "coeffs[1] must be a finite number, got '0'"),
        ({"model": "brown_conrady", "coeffs": [0.1, float("nan"), 0, 0, 0]}, "coeffs[1] must be a finite number"),
        ({"model": "brown_conrady", "coeffs": 0.1}, "coeffs must be a list of numbers"),
        ({"model": 5, "coeffs": [0.1, 0, 0, 0, 0]}, "model must be the name of a distortion model"),
        (
            {"model": "kannala_brandt4", "coeffs": [0.1, 0, 0, 0]},
            "distortion model 'kannala_brandt4' with coefficients",
        ),
        ({"model": "none", "coeffs": [0.1, 0, 0, 0, 0]}, "distortion model 'none' with coefficients not all 0"),
        (
            {"model": "brown_conrady", "coeffs": [1e6, 0, 0, 0, 0]},
            "of the image sees beyond the sensor (a lens: at most",
        ),
        (
            {"model": "brown_conrady", "coeffs": [1e308, 1e308, 0, 0, 0]},
            "of the image sees beyond the sensor (a lens: at most 25%)",
        ),
        (
            {"model": "rational_polynomial", "coeffs": [0, 0, 0, 0, 0, 0, 0, -1e30]},
            "the image sees 0% of the sensor's extent (a lens: at least 50%)",
        ),
    ],
    ids=[
        "short",
        "rational_short",
        "no_model",
        "string",
        "nan",
        "not_a_list",
        "model_number",
        "unsupported",
        "none",
        "k1_1e6",
        "k1_k2_1e308",
        "k6_minus_1e30",
    ],
)
def test_bad_distortion_is_a_dataset_error_naming_intrinsics_json(
    tiny_capture: Path, change: dict, problem: str
) -> None:
    (tiny_capture / "intrinsics.json").write_text(json.dumps(GOOD_INTRINSICS | change))
    assert_error("intrinsics.json", problem, lambda: CaptureDataset(tiny_capture))


def test_the_shared_real_captures_load(tmp_path: Path) -> None:
    """../shared/fixtures/osd_learn (real Kinect frames, no distortion recorded) loads as pinhole images."""
    root = PROJECT.parent / "shared" / "fixtures" / "osd_learn"
    if not (root / "intrinsics.json").is_file():
        pytest.skip(f"{root} is absent (a user's clone)")
    dataset = CaptureDataset(root)
    assert len(dataset) == 23 and not dataset.capture.distorted
    for frame in dataset:
        assert frame.rgb.shape == (480, 640, 3) and frame.instances and np.isfinite(frame.depth_m).any()
