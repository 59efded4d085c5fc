"""RGB-D captures saved the way the thesis saved RealSense frames.

Layout of a capture folder:
- `intrinsics.json`: `{"width", "height", "fx", "fy", "cx", "cy", "depth_scale"}`, pixels,
  and depth_scale in metres per depth unit (0.001 for millimetres);
- `color/NAME.png`: 8-bit colour (BGR as written by OpenCV) or single-channel image;
- `depth/NAME.png`: uint16 depth in units of depth_scale, 0 = no depth;
- `masks/NAME.png` (optional): uint8 or uint16 instance ids, 0 = background.
"""

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binpick.core.errors import DatasetError
from binpick.core.frame import Frame, Instance, Intrinsics
from binpick.data.checks import checked_intrinsics, require_positive
from binpick.data.images import find_by_stem, png_stems, read_depth_png, read_rgb, read_single_channel
from binpick.data.textfiles import read_json

INTRINSICS_FILE = "intrinsics.json"
PINHOLE_KEYS = ("width", "height", "fx", "fy", "cx", "cy")  # in the order of checked_intrinsics
INTRINSICS_KEYS = (*PINHOLE_KEYS, "depth_scale")


@dataclass(frozen=True)
class CaptureIntrinsics:
    intrinsics: Intrinsics
    depth_scale_m: float  # metres per depth unit


def read_intrinsics_json(path: Path) -> CaptureIntrinsics:
    """Parse `intrinsics.json` (see the module docstring for its keys).

    Raises DatasetError naming the file (and the key) when it cannot be read, is not a JSON
    object with each key once, or a value is out of range: width/height positive integers
    (pixels, at most MAX_FRAME_PIXELS in all), fx/fy finite and > 0, cx/cy finite,
    depth_scale finite and > 0 (metres per unit).
    """
    path = Path(path)
    data = read_json(path)
    if not isinstance(data, dict):
        raise DatasetError(path, "expected a JSON object with keys " + ", ".join(INTRINSICS_KEYS))
    missing = [k for k in INTRINSICS_KEYS if k not in data]
    if missing:
        raise DatasetError(path, f"missing key(s): {', '.join(missing)}")
    bad = [k for k in INTRINSICS_KEYS if not isinstance(data[k], (int, float)) or isinstance(data[k], bool)]
    if bad:
        raise DatasetError(path, f"value(s) of {', '.join(bad)} are not numbers")
    intrinsics = checked_intrinsics(path, data, PINHOLE_KEYS)
    return CaptureIntrinsics(intrinsics, require_positive(path, "depth_scale", data["depth_scale"]))


def write_intrinsics_json(path: Path, capture: CaptureIntrinsics) -> None:
    k = capture.intrinsics
    data = {"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
            "depth_scale": capture.depth_scale_m}
    Path(path).write_text(json.dumps(data, indent=1))


class CaptureDataset:
    """Frames of a capture folder, loaded lazily; frame ids are the stems of `color/` and `depth/`."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise DatasetError(self.root, "dataset root does not exist or is not a folder")
        self.capture = read_intrinsics_json(self.root / INTRINSICS_FILE)
        color = self.root / "color"
        if not color.is_dir():
            raise DatasetError(color, "empty dataset: no color/ folder")
        # A frame with a color but no depth image, or the reverse, is listed and fails to load.
        depth = self.root / "depth"
        self.frame_ids = sorted(set(png_stems(color)) | set(png_stems(depth) if depth.is_dir() else []))
        if not self.frame_ids:
            raise DatasetError(color, "empty dataset: no PNG images")

    def __len__(self) -> int:
        return len(self.frame_ids)

    def __iter__(self) -> Iterator[Frame]:
        return (self.load(frame_id) for frame_id in self.frame_ids)

    def load(self, frame_id: str) -> Frame:
        k = self.capture.intrinsics
        color_path = find_by_stem(self.root / "color", frame_id)
        if color_path is None:
            raise DatasetError(self.root / "color" / f"{frame_id}.png", f"frame '{frame_id}' has no color image")
        rgb = read_rgb(color_path)
        if rgb.shape[:2] != (k.height, k.width):
            raise DatasetError(color_path, f"image is {rgb.shape[1]}x{rgb.shape[0]}, intrinsics.json says {k.width}x{k.height}")
        depth_path = find_by_stem(self.root / "depth", frame_id)
        if depth_path is None:
            raise DatasetError(self.root / "depth" / f"{frame_id}.png", f"frame '{frame_id}' has no depth image")
        codes = read_depth_png(depth_path)
        if codes.shape != rgb.shape[:2]:
            raise DatasetError(depth_path, f"depth is {codes.shape[1]}x{codes.shape[0]}, color {color_path.name} is {rgb.shape[1]}x{rgb.shape[0]}")
        depth_m = (codes.astype(np.float32) * np.float32(self.capture.depth_scale_m))
        depth_m[codes == 0] = np.nan
        instances = None
        mask_path = find_by_stem(self.root / "masks", frame_id) if (self.root / "masks").is_dir() else None
        if mask_path is not None:
            ids_image = read_single_channel(mask_path, (np.uint8, np.uint16))
            if ids_image.shape != rgb.shape[:2]:
                raise DatasetError(mask_path, f"mask image is {ids_image.shape[1]}x{ids_image.shape[0]}, color is {rgb.shape[1]}x{rgb.shape[0]}")
            instances = tuple(Instance(int(i), ids_image == i, None) for i in np.unique(ids_image) if i != 0)
        return Frame(frame_id, rgb, depth_m, k, instances)
