"""Checks of the numbers read from dataset files, each failure a DatasetError naming the file and the key."""

import math
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from binpick.core.errors import DatasetError
from binpick.core.frame import Intrinsics

# Largest frame (width x height, pixels) a dataset may declare. The masks stage needs about
# 1.4 kB of memory per pixel (16.4 GB RSS measured for one 4000x3000 = 12 MP frame), so 4 MP
# is about 5.5 GB: well inside the 24 GB machine with room for the rest of the pipeline,
# while the real frames (at most 1296x1024 = 1.3 MP, about 1.8 GB) and full HD
# (1920x1080 = 2.1 MP, about 2.8 GB) pass with a margin.
MAX_FRAME_PIXELS = 4_000_000
# A pinhole camera's field of view on each axis (degrees, 2 atan(size / 2 f)): a focal length that
# gives less than 1 degree (fx above 36,000 px for 640 px) or more than 170 degrees (a pinhole
# cannot reach 180) is a wrong number or unit, not a lens.
FIELD_OF_VIEW_DEG = (1.0, 170.0)
# A depth image's unit (metres per depth code): from 1 micrometre (16-bit codes then reach 6.5 cm)
# to 1 cm (codes of 1 cm cannot tell a part from the one under it); RealSense's 1 mm and 0.1 mm,
# Kinect's 1 mm and BOP's 0.1-1 mm lie well inside.
DEPTH_UNIT_M = (1e-6, 1e-2)
METRES_PER = {"m": 1.0, "mm": 1e-3}  # the units the files give depth units in


def require_folder(root: Path) -> None:
    """DatasetError naming `root` unless it is a folder (a dataset root)."""
    if not root.is_dir():
        raise DatasetError(root, "dataset root does not exist or is not a folder")


def require_number(path: Path, key: str, value: object, expected: str, accept: Callable[[float], bool]) -> float:
    """`value` as a float when it is a number (not a bool) that `accept`s; else DatasetError
    "KEY must be EXPECTED, got VALUE"."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not accept(float(value)):
        raise DatasetError(path, f"{key} must be {expected}, got {value!r}")
    return float(value)


def require_finite(path: Path, key: str, value: object) -> float:
    return require_number(path, key, value, "a finite number", math.isfinite)


def require_positive(path: Path, key: str, value: object) -> float:
    return require_number(path, key, value, "a finite number > 0", lambda v: math.isfinite(v) and v > 0)


def require_non_negative(path: Path, key: str, value: object) -> float:
    return require_number(path, key, value, "a finite number >= 0", lambda v: math.isfinite(v) and v >= 0)


def require_fraction(path: Path, key: str, value: object) -> float:
    return require_number(path, key, value, "a finite number in [0, 1]", lambda v: 0 <= v <= 1)


def require_integer(path: Path, key: str, value: object) -> int:
    """An integral number (2 or 2.0, not 1.7) as an int."""
    return int(require_number(path, key, value, "an integer", float.is_integer))


def require_positive_integer(path: Path, key: str, value: object) -> int:
    return int(require_number(path, key, value, "a positive integer", lambda v: v.is_integer() and v >= 1))


def require_depth_unit(path: Path, key: str, value: object, unit: str) -> float:
    """`value`, a depth unit (the length of one depth code) given in `unit` ("m" or "mm"), as a
    float when it is a number whose metres lie in DEPTH_UNIT_M; else DatasetError."""
    low, high = (m / METRES_PER[unit] for m in DEPTH_UNIT_M)
    return require_number(
        path,
        key,
        value,
        f"a depth unit from {low:g} to {high:g} {unit}",
        lambda v: math.isfinite(v) and low <= v <= high,
    )


def require_rotation(path: Path, what: str, rotation: np.ndarray, tolerance: float) -> None:
    """DatasetError naming `what` unless `rotation` (3, 3) is a rotation: orthonormal within
    `tolerance` (largest |R^T R - I| entry) and of determinant +1 (not a reflection)."""
    deviation = np.abs(rotation.T @ rotation - np.eye(3)).max()
    if deviation > tolerance:
        raise DatasetError(
            path, f"{what} is not a rotation: |R^T R - I| reaches {deviation:.3g} (tolerance {tolerance:g})"
        )
    if np.linalg.det(rotation) < 0:
        raise DatasetError(path, f"{what} is a reflection (determinant -1), not a rotation")


def checked_intrinsics(
    path: Path, values: Mapping[str, object], keys: tuple[str, str, str, str, str, str]
) -> Intrinsics:
    """Intrinsics from the file's values of `keys`, named as in the file, in the order
    (width, height, fx, fy, cx, cy): sizes positive integers (pixels) of at most
    MAX_FRAME_PIXELS in all, focal lengths finite and > 0 with a field of view in
    FIELD_OF_VIEW_DEG on each axis, principal point inside the image (pixels).
    """
    width_key, height_key, fx_key, fy_key, cx_key, cy_key = keys
    width = require_positive_integer(path, width_key, values[width_key])
    height = require_positive_integer(path, height_key, values[height_key])
    if width * height > MAX_FRAME_PIXELS:
        raise DatasetError(
            path,
            f"image size {width}x{height} ({width * height / 1e6:.1f} megapixels) is above the limit of "
            f"{MAX_FRAME_PIXELS / 1e6:.1f} megapixels (MAX_FRAME_PIXELS in binpick/data/checks.py, "
            "set by the memory the masks stage needs per pixel)",
        )
    low, high = FIELD_OF_VIEW_DEG
    focal = {}
    for key, size in ((fx_key, width), (fy_key, height)):
        f = focal[key] = require_positive(path, key, values[key])
        field_of_view = math.degrees(2 * math.atan(size / 2 / f))
        if not low <= field_of_view <= high:
            raise DatasetError(
                path,
                f"{key} = {f:g} px gives a field of view of {field_of_view:.3g} degrees over {size} px "
                f"(a pinhole lens: {low:g} to {high:g}): check the value and its unit (pixels)",
            )
    centre = {}
    for key, size in ((cx_key, width), (cy_key, height)):
        c = centre[key] = require_finite(path, key, values[key])
        if not 0 <= c <= size:
            raise DatasetError(path, f"{key} = {c:g} px: the principal point lies outside the image (0 to {size} px)")
    return Intrinsics(width, height, focal[fx_key], focal[fy_key], centre[cx_key], centre[cy_key])
