"""The capture loader (RealSense-style folders) and the capture script's missing-package error."""

import json
from pathlib import Path

import numpy as np
import pytest

from binpick.data.capture import CaptureDataset
from binpick.core.errors import DatasetError
from binpick.data.images import write_png
from binpick.data.realsense import main as realsense_main
from tests.conftest import TINY_H, TINY_W
from tests.test_sileane import assert_error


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


def test_color_is_converted_from_bgr(tiny_capture: Path) -> None:
    rgb = np.zeros((TINY_H, TINY_W, 3), np.uint8)
    rgb[..., 0] = 200  # red
    write_png(tiny_capture / "color" / "frame_0001.png", rgb)  # write_png takes RGB, stores BGR
    frame = CaptureDataset(tiny_capture).load("frame_0001")
    assert (frame.rgb[..., 0] == 200).all() and (frame.rgb[..., 2] == 0).all()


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
        ({"width": 32, "height": 24, "fx": "forty", "fy": 40, "cx": 15.5, "cy": 11.5, "depth_scale": 0.001},
         "value(s) of fx are not numbers"),
        ({"width": 32, "height": 24, "fx": 40, "fy": 40, "cx": 15.5, "cy": 11.5, "depth_scale": 0}, "depth_scale must be positive"),
        ([1, 2], "expected a JSON object"),
    ],
)
def test_bad_intrinsics(tiny_capture: Path, content, problem: str) -> None:
    (tiny_capture / "intrinsics.json").write_text(json.dumps(content))
    assert_error("intrinsics.json", problem, lambda: CaptureDataset(tiny_capture))


def test_intrinsics_not_json(tiny_capture: Path) -> None:
    (tiny_capture / "intrinsics.json").write_text("{width: 640")
    assert_error("intrinsics.json", "not valid JSON", lambda: CaptureDataset(tiny_capture))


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
