"""Reading and writing PNG images (and reading the JPEG and TIFF images of BOP datasets) with
checks that name the file on failure."""

import itertools
import struct
from pathlib import Path

import cv2
import numpy as np

from binpick.core.errors import DatasetError
from binpick.data.checks import MAX_FRAME_PIXELS

PNG_SUFFIX = ".png"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"  # the first 8 bytes of every PNG; its IHDR width and height follow at 16-24
PNG_SUFFIX_CASES = tuple("." + "".join(letters) for letters in itertools.product(*zip("PNG", "png")))  # .PNG ... .png


def read_png(path: Path, expected_dtype: type | tuple[type, ...] | None = None) -> np.ndarray:
    """Read a PNG (or any image OpenCV decodes: JPEG, TIFF) as stored (no conversion): (H, W)
    or (H, W, C) in file channel order.

    Raises DatasetError naming the file when it is missing, not a decodable image, or
    not of `expected_dtype`.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, "file not found")
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as exc:
        raise DatasetError(path, f"cannot be read ({exc.strerror or type(exc).__name__})") from None
    if data[:8].tobytes() == PNG_SIGNATURE and data.size >= 24:  # the header's size, before decoding it all
        width, height = struct.unpack(">II", data[16:24].tobytes())
        if width * height > MAX_FRAME_PIXELS:
            raise DatasetError(
                path,
                f"{width}x{height} pixels ({width * height / 1e6:.1f} megapixels) is above the limit of "
                f"{MAX_FRAME_PIXELS / 1e6:.1f} megapixels (MAX_FRAME_PIXELS in binpick/data/checks.py): not decoded",
            )
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        kind = path.suffix.lstrip(".").upper() or "PNG"
        raise DatasetError(path, f"not a readable {kind} image (corrupt, truncated or empty file)")
    if expected_dtype is not None:
        allowed = expected_dtype if isinstance(expected_dtype, tuple) else (expected_dtype,)
        if image.dtype not in [np.dtype(t) for t in allowed]:
            names = " or ".join(np.dtype(t).name for t in allowed)
            raise DatasetError(path, f"expected a {names} image, got {image.dtype.name} with shape {image.shape}")
    return image


def read_rgb(path: Path) -> np.ndarray:
    """An 8- or 16-bit colour or single-channel intensity image (PNG, JPEG, TIFF) as (H, W, 3)
    uint8 RGB; 16-bit values are scaled to 8 bits (value / 257, rounded: 65535 -> 255)."""
    image = read_png(path, (np.uint8, np.uint16))
    if image.dtype == np.uint16:
        image = np.round(image / 257).astype(np.uint8)
    if image.ndim == 2:
        return np.repeat(image[:, :, None], 3, axis=2)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    if image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    raise DatasetError(path, f"expected 1, 3 or 4 channels, got {image.shape[2]}")


def read_single_channel(path: Path, expected_dtype: type | tuple[type, ...]) -> np.ndarray:
    """A single-channel PNG (H, W) of the expected integer type."""
    image = read_png(path, expected_dtype)
    if image.ndim != 2:
        raise DatasetError(path, f"expected a single-channel image, got shape {image.shape}")
    return image


def write_png(path: Path, image: np.ndarray) -> None:
    """Write (H, W) or (H, W, 3) RGB uint8/uint16 as PNG, creating parent folders."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"{path}: could not write PNG")


def find_by_stem(folder: Path, stem: str, suffixes: tuple[str, ...] = PNG_SUFFIX_CASES) -> Path | None:
    """The file `folder/STEM.png` with any case of the extension (or with the first of
    `suffixes` that exists), or None. Two different files of the stem whose suffixes differ
    only in case (`X.png` and `X.PNG`, which a case-sensitive file system keeps apart) are
    refused (DatasetError naming both): which one is the frame cannot be told.

    The stem is taken literally: `[`, `*` or `?` in it are characters, not a pattern.
    """
    found = [path for path in (folder / (stem + suffix) for suffix in suffixes) if path.is_file()]
    for other in found[1:]:
        if other.suffix.lower() == found[0].suffix.lower() and not other.samefile(found[0]):
            raise DatasetError(other, f"{found[0].name} is here too: two files for one image of '{stem}', keep one")
    return found[0] if found else None


def png_stems(folder: Path) -> list[str]:
    """Sorted stems of the PNG files in `folder` (extension case-insensitive)."""
    return sorted(p.stem for p in folder.iterdir() if p.is_file() and p.suffix.lower() == PNG_SUFFIX)


def read_depth_png(path: Path) -> np.ndarray:
    """A 16-bit single-channel depth PNG (or TIFF) (H, W) uint16; an 8-bit one is refused (it
    cannot hold metric depth)."""
    image = read_single_channel(path, (np.uint16, np.uint8))
    if image.dtype == np.uint8:
        raise DatasetError(path, "depth PNG is 8-bit; depth must be 16-bit single-channel")
    return image


def depth_from_units(codes: np.ndarray, metres_per_unit: float) -> np.ndarray:
    """Depth (H, W) float32 metres of uint16 depth codes (H, W) in units of `metres_per_unit`;
    code 0 (no depth) is NaN."""
    depth_m = codes.astype(np.float32) * np.float32(metres_per_unit)
    depth_m[codes == 0] = np.nan
    return depth_m
