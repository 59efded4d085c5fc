"""RGB-D captures saved the way the thesis saved RealSense frames.

Layout of a capture folder:
- `intrinsics.json`: `{"width", "height", "fx", "fy", "cx", "cy", "depth_scale"}`, pixels,
  and depth_scale in metres per depth unit (0.001 for millimetres), and optionally the lens
  distortion of the colour image (and of the depth aligned to it): `"model"` and `"coeffs"`
  (see "Lens distortion");
- `color/NAME.png`: 8- or 16-bit colour (BGR as written by OpenCV) or single-channel image;
- `depth/NAME.png`: uint16 depth in units of depth_scale, 0 = no depth;
- `masks/NAME.png` (optional): uint8 or uint16 instance ids, 0 = background; masks made on
  point clouds (such as the OSD captures') label only the pixels with measured depth, and
  the loader's `masks_on_depth_only` (`dataset.masks_on_depth_only`) says so: the pixels
  without depth are then neither object nor background to the metrics;
- `extrinsics.json` (optional): `{"camera_to_world": [[r11, r12, r13, tx], [r21, r22, r23, ty],
  [r31, r32, r33, tz], [0, 0, 0, 1]]}`, the camera pose as a 4x4 homogeneous rigid transform
  (rows, t in metres) mapping camera-frame points (x right, y down, z forward) to the world
  frame, `p_world = R p_cam + t`; the frames' `camera_to_world` (None without the file). The
  file beside `intrinsics.json` is the folder's (`extrinsics_beside`), for loose files too.

Lens distortion: `model` names the distortion model of the coefficients `coeffs`, OpenCV's
model in OpenCV's order (`DISTORTION_COEFFICIENTS`): `brown_conrady` (librealsense's name)
or `plumb_bob` (ROS's name), 5 coefficients k1, k2, p1, p2, k3; `rational_polynomial` (ROS;
the Azure Kinect), 8 coefficients k1, k2, p1, p2, k3, k4, k5, k6; or `none` (no `coeffs`, or
all 0). Another model (librealsense's `inverse_brown_conrady`, `modified_brown_conrady`,
`ftheta`, `kannala_brandt4`) is accepted only with its coefficients all 0 (as RealSense
colour streams often report them): there is nothing to undo. Without the keys the images are
taken as pinhole images. With a distortion, the loader undistorts the colour, depth and mask
images of every frame onto the pinhole camera of fx, fy, cx, cy (OpenCV's
`initUndistortRectifyMap` with the same camera matrix, then `remap`), so that the Frame's
`Intrinsics` are exact for its pixels: colour bilinearly; depth and masks by nearest
neighbour, so that no depth value or instance id is invented (a pixel takes the value of the
distorted pixel nearest to where it sees; 0, no depth, stays 0, hence NaN). Pixels that see
beyond the distorted image's edges are black, have no depth and are background.
"""

import functools
import json
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from binpick.core.errors import DatasetError
from binpick.core.frame import Frame, Instance, Intrinsics
from binpick.data.checks import checked_intrinsics, require_depth_unit, require_finite, require_folder, require_rotation
from binpick.data.images import depth_from_units, find_by_stem, png_stems, read_depth_png, read_rgb, read_single_channel
from binpick.data.textfiles import read_json

INTRINSICS_FILE = "intrinsics.json"
PINHOLE_KEYS = ("width", "height", "fx", "fy", "cx", "cy")  # in the order of checked_intrinsics
INTRINSICS_KEYS = (*PINHOLE_KEYS, "depth_scale")
EXTRINSICS_FILE = "extrinsics.json"
EXTRINSICS_KEY = "camera_to_world"
ROTATION_TOLERANCE = 1e-6  # largest |R^T R - I| entry of an extrinsics rotation
NO_DISTORTION = "none"
MAX_UNSEEN_SHARE = 0.25  # require_lens_like: the largest share of the undistorted image that may see beyond the sensor
MIN_SENSOR_SPAN = 0.5  # require_lens_like: the least share of the sensor's width and height the undistorted image sees
DISTORTION_COEFFICIENTS = {  # distortion model -> its coefficients in `coeffs`, OpenCV's names and order
    "brown_conrady": ("k1", "k2", "p1", "p2", "k3"),  # librealsense's name
    "plumb_bob": ("k1", "k2", "p1", "p2", "k3"),  # ROS's name of the same model
    "rational_polynomial": ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),  # ROS; the Azure Kinect
}


@dataclass(frozen=True)
class CaptureIntrinsics:
    intrinsics: Intrinsics
    depth_scale_m: float  # metres per depth unit
    distortion_model: str = NO_DISTORTION  # intrinsics.json's `model` (module docstring, "Lens distortion")
    distortion_coeffs: tuple[float, ...] = ()  # its `coeffs`, in the order of DISTORTION_COEFFICIENTS

    @property
    def distorted(self) -> bool:
        """Whether the images must be undistorted: a model of DISTORTION_COEFFICIENTS with a coefficient not 0."""
        return self.distortion_model in DISTORTION_COEFFICIENTS and any(self.distortion_coeffs)


def read_distortion(path: Path, data: dict) -> tuple[str, tuple[float, ...]]:
    """(model, coefficients) of intrinsics.json's optional `model` and `coeffs` (module
    docstring); (NO_DISTORTION, ()) without them. DatasetError naming the file when `coeffs`
    comes without `model`, is not a list of finite numbers, has the wrong length for its
    model, or is not all 0 for a model that cannot be undone."""
    if "coeffs" in data and "model" not in data:
        raise DatasetError(path, "coeffs given without model (the distortion model they belong to, e.g. brown_conrady)")
    model, values = data.get("model", NO_DISTORTION), data.get("coeffs", [])
    if not isinstance(model, str):
        raise DatasetError(path, f"model must be the name of a distortion model, got {model!r}")
    if not isinstance(values, list):
        raise DatasetError(path, f"coeffs must be a list of numbers, got {values!r}")
    coeffs = tuple(require_finite(path, f"coeffs[{i}]", value) for i, value in enumerate(values))
    if model in DISTORTION_COEFFICIENTS and len(coeffs) != len(DISTORTION_COEFFICIENTS[model]):
        names = DISTORTION_COEFFICIENTS[model]
        raise DatasetError(
            path, f"coeffs of model {model} must be {len(names)} numbers ({', '.join(names)}), got {len(coeffs)}"
        )
    if model not in DISTORTION_COEFFICIENTS and any(coeffs):
        raise DatasetError(
            path,
            f"distortion model {model!r} with coefficients not all 0 cannot be undone: the "
            f"loader undistorts {', '.join(DISTORTION_COEFFICIENTS)} (or none)",
        )
    return model, coeffs


def read_intrinsics_json(path: Path) -> CaptureIntrinsics:
    """Parse `intrinsics.json` (see the module docstring for its keys).

    Raises DatasetError naming the file (and the key) when it cannot be read, is not a JSON
    object with each key once, or a value is out of range: width/height positive integers
    (pixels, at most MAX_FRAME_PIXELS in all), fx/fy finite and > 0, cx/cy finite,
    depth_scale a depth unit (metres per unit) in DEPTH_UNIT_M, and the optional `model` and `coeffs` as
    `read_distortion` checks them.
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
    depth_scale_m = require_depth_unit(path, "depth_scale", data["depth_scale"], "m")
    capture = CaptureIntrinsics(intrinsics, depth_scale_m, *read_distortion(path, data))
    if capture.distorted:
        require_lens_like(path, capture)
    return capture


def require_lens_like(path: Path, capture: CaptureIntrinsics) -> None:
    """DatasetError naming the file unless undistorting with `capture`'s coefficients looks like
    undoing a lens: at most MAX_UNSEEN_SHARE of the pinhole image sees beyond the sensor, and
    what it sees spans at least MIN_SENSOR_SPAN of the sensor's width and of its height
    (coefficients that fold the image, send it off the sensor or shrink it to a point fail)."""
    map_x, map_y = undistortion_maps(capture)
    k = capture.intrinsics
    with np.errstate(invalid="ignore"):
        inside = (map_x >= 0) & (map_x <= k.width - 1) & (map_y >= 0) & (map_y <= k.height - 1)
    unseen = 1.0 - float(inside.mean())
    coeffs = ", ".join(f"{c:g}" for c in capture.distortion_coeffs)
    if unseen > MAX_UNSEEN_SHARE:
        raise DatasetError(
            path,
            f"coeffs [{coeffs}]: undistorted with them, {unseen:.0%} of the image sees beyond the sensor "
            f"(a lens: at most {MAX_UNSEEN_SHARE:.0%}); check the coefficients and their order",
        )
    span = min(np.ptp(map_x[inside]) / (k.width - 1), np.ptp(map_y[inside]) / (k.height - 1))
    if span < MIN_SENSOR_SPAN:
        raise DatasetError(
            path,
            f"coeffs [{coeffs}]: undistorted with them, the image sees {span:.0%} of the sensor's extent "
            f"(a lens: at least {MIN_SENSOR_SPAN:.0%}); check the coefficients and their order",
        )


def write_intrinsics_json(path: Path, capture: CaptureIntrinsics) -> None:
    """Write `intrinsics.json` (module docstring); `model` and `coeffs` only when a distortion model is recorded."""
    k = capture.intrinsics
    data = {
        "width": k.width,
        "height": k.height,
        "fx": k.fx,
        "fy": k.fy,
        "cx": k.cx,
        "cy": k.cy,
        "depth_scale": capture.depth_scale_m,
    }
    if capture.distortion_model != NO_DISTORTION or capture.distortion_coeffs:
        data |= {"model": capture.distortion_model, "coeffs": list(capture.distortion_coeffs)}
    Path(path).write_text(json.dumps(data, indent=1))


@functools.lru_cache(maxsize=8)
def undistortion_maps(capture: CaptureIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """(map_x, map_y), each (H, W) float32 pixels: where in the distorted image each pixel of
    the pinhole image of `capture.intrinsics` sees (OpenCV's initUndistortRectifyMap, the same
    camera matrix before and after). Computed once per camera."""
    k = capture.intrinsics
    matrix = np.array([[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])
    return cv2.initUndistortRectifyMap(
        matrix, np.array(capture.distortion_coeffs), None, matrix, (k.width, k.height), cv2.CV_32FC1
    )


def undistorted(image: np.ndarray, capture: CaptureIntrinsics, nearest: bool) -> np.ndarray:
    """`image` (H, W) or (H, W, C) resampled onto the pinhole camera of `capture.intrinsics`
    (module docstring, "Lens distortion"): bilinearly, or with `nearest` from the nearest
    pixel (depth codes, instance ids: no value is invented). Pixels that see beyond the
    image's edges are 0. The image itself when `capture` has no distortion."""
    if not capture.distorted:
        return image
    map_x, map_y = undistortion_maps(capture)
    return cv2.remap(
        image,
        map_x,
        map_y,
        cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )


def read_extrinsics_json(path: Path) -> np.ndarray:
    """The camera -> world transform (4, 4) float64, read-only, of `extrinsics.json` (see the module docstring).

    Raises DatasetError naming the file when it cannot be read, is not a JSON object with
    the `camera_to_world` key, the value is not a 4x4 list of finite numbers, its last row
    is not exactly 0 0 0 1, or its 3x3 block is not a rotation (orthonormal within
    ROTATION_TOLERANCE, determinant +1).
    """
    path = Path(path)
    data = read_json(path)
    if not isinstance(data, dict) or EXTRINSICS_KEY not in data:
        raise DatasetError(path, f"expected a JSON object with the key {EXTRINSICS_KEY}")
    rows = data[EXTRINSICS_KEY]
    if not (isinstance(rows, list) and len(rows) == 4 and all(isinstance(r, list) and len(r) == 4 for r in rows)):
        raise DatasetError(path, f"{EXTRINSICS_KEY} must be a 4x4 list of lists (4 rows of 4 numbers), got {rows!r}")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for r in rows for v in r):
        raise DatasetError(path, f"{EXTRINSICS_KEY} holds a value that is not a number: {rows!r}")
    matrix = np.array(rows, dtype=np.float64)
    if not np.isfinite(matrix).all():
        raise DatasetError(path, f"{EXTRINSICS_KEY} holds a value that is not finite: {rows!r}")
    if not (matrix[3] == [0.0, 0.0, 0.0, 1.0]).all():
        raise DatasetError(path, f"the last row of {EXTRINSICS_KEY} must be 0 0 0 1, got {rows[3]!r}")
    require_rotation(path, f"the 3x3 block of {EXTRINSICS_KEY}", matrix[:3, :3], ROTATION_TOLERANCE)
    matrix.setflags(write=False)  # one array shared by every frame of the dataset
    return matrix


def extrinsics_beside(intrinsics_path: Path) -> Path | None:
    """The `extrinsics.json` in the folder of an `intrinsics.json`, None when there is none: the
    camera pose of the frames that intrinsics.json describes."""
    path = Path(intrinsics_path).parent / EXTRINSICS_FILE
    return path if path.exists() else None


class CaptureDataset:
    """Frames of a capture folder, loaded lazily; frame ids are the stems of `color/` and `depth/`.

    With `masks_on_depth_only`, the masks label only the pixels with measured depth (masks made
    on point clouds): each frame's `ground_truth_defined` is its measured depth, and its
    instances are cut to it (an instance with no measured pixel left is dropped).
    """

    def __init__(self, root: str | Path, masks_on_depth_only: bool = False) -> None:
        self.root = Path(root)
        self.masks_on_depth_only = masks_on_depth_only
        require_folder(self.root)
        self.capture = read_intrinsics_json(self.root / INTRINSICS_FILE)
        extrinsics = extrinsics_beside(self.root / INTRINSICS_FILE)
        self.camera_to_world = None if extrinsics is None else read_extrinsics_json(extrinsics)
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
        color_path = find_by_stem(self.root / "color", frame_id)
        if color_path is None:
            raise DatasetError(self.root / "color" / f"{frame_id}.png", f"frame '{frame_id}' has no color image")
        depth_path = find_by_stem(self.root / "depth", frame_id)
        if depth_path is None:
            raise DatasetError(self.root / "depth" / f"{frame_id}.png", f"frame '{frame_id}' has no depth image")
        mask_path = find_by_stem(self.root / "masks", frame_id) if (self.root / "masks").is_dir() else None
        frame = capture_frame(frame_id, color_path, depth_path, self.capture, mask_path, self.camera_to_world)
        if not self.masks_on_depth_only or frame.instances is None:
            return frame
        measured = np.isfinite(frame.depth_m)
        return replace(
            frame,
            ground_truth_defined=measured,
            instances=tuple(replace(i, mask=i.mask & measured) for i in frame.instances if (i.mask & measured).any()),
        )


def capture_frame(
    frame_id: str,
    color_path: Path,
    depth_path: Path,
    capture: CaptureIntrinsics,
    mask_path: Path | None = None,
    camera_to_world: np.ndarray | None = None,
) -> Frame:
    """One frame from its files in the capture format (module docstring), undistorted where
    `capture` has a lens distortion; each problem a DatasetError naming the file."""
    k = capture.intrinsics
    rgb = read_rgb(color_path)
    if rgb.shape[:2] != (k.height, k.width):
        raise DatasetError(
            color_path, f"image is {rgb.shape[1]}x{rgb.shape[0]}, intrinsics.json says {k.width}x{k.height}"
        )
    codes = read_depth_png(depth_path)
    if codes.shape != rgb.shape[:2]:
        raise DatasetError(
            depth_path,
            f"depth is {codes.shape[1]}x{codes.shape[0]}, color {color_path.name} is {rgb.shape[1]}x{rgb.shape[0]}",
        )
    depth_m = depth_from_units(undistorted(codes, capture, nearest=True), capture.depth_scale_m)
    instances = None
    if mask_path is not None:
        ids_image = read_single_channel(mask_path, (np.uint8, np.uint16))
        if ids_image.shape != rgb.shape[:2]:
            raise DatasetError(
                mask_path,
                f"mask image is {ids_image.shape[1]}x{ids_image.shape[0]}, color is {rgb.shape[1]}x{rgb.shape[0]}",
            )
        ids_image = undistorted(ids_image, capture, nearest=True)
        instances = tuple(Instance(int(i), ids_image == i, None) for i in np.unique(ids_image) if i != 0)
    return Frame(
        frame_id, undistorted(rgb, capture, nearest=False), depth_m, k, instances, camera_to_world=camera_to_world
    )


def read_capture_frame(
    color_path: Path, depth_path: Path, intrinsics_path: Path, extrinsics_path: Path | None = None
) -> Frame:
    """A single frame given as loose files of the capture format (the frame id is the colour
    file's stem): `intrinsics.json`, optionally `extrinsics.json` (`extrinsics_beside` gives
    the one a capture folder would use)."""
    camera_to_world = None if extrinsics_path is None else read_extrinsics_json(extrinsics_path)
    return capture_frame(
        Path(color_path).stem,
        Path(color_path),
        Path(depth_path),
        read_intrinsics_json(intrinsics_path),
        None,
        camera_to_world,
    )
