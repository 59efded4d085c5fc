"""The Siléane dataset format: reading and writing scenes.

Two layouts are read:
- a dataset folder (one object, e.g. `brick/`): `rgb/`, `depth/`, optional `depth_gt/`,
  `segmentation/` and `gt/`, scenes paired by file stem, `camera_params.txt`;
- a single-frame folder: `rgb.PNG`, `depth.PNG` (optional `depth_gt.PNG`,
  `segmentation.PNG`, `gt.json`) and `camera_params.txt` side by side; the frame id is the
  folder's name.
PNG extensions are matched case-insensitively.
"""

import json
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binpick.core.errors import DatasetError
from binpick.core.frame import Frame, Instance, Intrinsics
from binpick.data.checks import (
    checked_intrinsics,
    require_finite,
    require_folder,
    require_fraction,
    require_integer,
    require_non_negative,
)
from binpick.data.images import find_by_stem, png_stems, read_depth_png, read_rgb, read_single_channel, write_png
from binpick.data.mesh import Pose, quaternion_wxyz_to_matrix
from binpick.data.textfiles import read_json, read_text

DEPTH_MAX_CODE = 65535  # 16-bit code of "no depth" (white)
CAMERA_PARAMS_FILE = "camera_params.txt"
MESH_FILE = "mesh.ply"  # the mesh of the folder's one object type (object frame, metres)
CAMERA_INTRINSICS_KEYS = ("width", "height", "fu", "fv", "cu", "cv")  # in the order of checked_intrinsics
CAMERA_KEYS = (*CAMERA_INTRINSICS_KEYS, "clip_start", "clip_end", "location", "rotation")
CAMERA_KEY_LENGTHS = {"location": 3, "rotation": 4}
QUATERNION_TOLERANCE = 1e-4  # largest | |q| - 1 | of camera_params.txt's rotation (files print 9-10 digits)


@dataclass(frozen=True)
class SileaneCamera:
    """Contents of `camera_params.txt`: intrinsics, depth clip range (metres) and pose.

    The pose maps camera-frame points to the world frame: `p_world = R p_cam + location`,
    with R from the `rotation` quaternion (w, x, y, z).
    """

    intrinsics: Intrinsics
    clip_start_m: float
    clip_end_m: float
    location_m: np.ndarray  # (3,)
    rotation_wxyz: np.ndarray  # (4,)

    @property
    def camera_to_world(self) -> Pose:
        return Pose(quaternion_wxyz_to_matrix(self.rotation_wxyz), np.asarray(self.location_m, dtype=np.float64))


def read_camera_params(path: Path) -> SileaneCamera:
    """Parse a tab- or space-separated `camera_params.txt` (`#` starts a comment line).

    Raises DatasetError naming the file (and the key) when it cannot be read, a key is
    missing, given twice or has the wrong number of values, or a value is out of range:
    width/height positive integers (pixels, at most MAX_FRAME_PIXELS in all), fu/fv > 0 with a
    field of view in FIELD_OF_VIEW_DEG, cu/cv inside the image, 0 <= clip_start < clip_end finite
    (metres), location finite, rotation a unit quaternion (w, x, y, z) within QUATERNION_TOLERANCE.
    """
    path = Path(path)
    values: dict[str, list[float]] = {}
    first_line: dict[str, int] = {}
    for number, line in enumerate(read_text(path).splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        key, raw = parts[0], parts[1:]
        if key in first_line:
            raise DatasetError(path, f"line {number}: '{key}' given twice (first on line {first_line[key]})")
        first_line[key] = number
        try:
            values[key] = [float(v) for v in raw]
        except ValueError:
            raise DatasetError(path, f"line {number}: value of '{key}' is not a number: {' '.join(raw)!r}") from None
    missing = [k for k in CAMERA_KEYS if k not in values]
    if missing:
        raise DatasetError(path, f"missing key(s): {', '.join(missing)}")
    for key in CAMERA_KEYS:
        expected = CAMERA_KEY_LENGTHS.get(key, 1)
        if len(values[key]) != expected:
            raise DatasetError(path, f"'{key}' needs {expected} number(s), got {len(values[key])}")
    v = {k: values[k] if k in CAMERA_KEY_LENGTHS else values[k][0] for k in CAMERA_KEYS}
    intrinsics = checked_intrinsics(path, v, CAMERA_INTRINSICS_KEYS)
    clip_start = require_non_negative(path, "clip_start", v["clip_start"])
    clip_end = require_finite(path, "clip_end", v["clip_end"])
    if clip_end <= clip_start:
        raise DatasetError(path, f"clip_end ({clip_end}) must exceed clip_start ({clip_start})")
    for key in ("location", "rotation"):
        if not np.isfinite(v[key]).all():
            raise DatasetError(path, f"'{key}' has a value that is not a finite number: {v[key]}")
    norm = float(np.linalg.norm(v["rotation"]))
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        raise DatasetError(
            path,
            f"'rotation' is not a unit quaternion (w, x, y, z): its norm is {norm:.6g} "
            f"(tolerance {QUATERNION_TOLERANCE:g})",
        )
    return SileaneCamera(intrinsics, clip_start, clip_end, np.array(v["location"]), np.array(v["rotation"]))


def write_camera_params(path: Path, camera: SileaneCamera) -> None:
    """Write `camera_params.txt` in the Siléane layout (tab-separated)."""
    k = camera.intrinsics
    rows = {
        "width": [k.width],
        "height": [k.height],
        "fu": [k.fx],
        "fv": [k.fy],
        "cu": [k.cx],
        "cv": [k.cy],
        "clip_start": [camera.clip_start_m],
        "clip_end": [camera.clip_end_m],
        "location": list(camera.location_m),
        "rotation": list(camera.rotation_wxyz),
    }
    text = "".join(f"{key}\t" + "\t".join(f"{float(x):.9g}" for x in vals) + "\n" for key, vals in rows.items())
    Path(path).write_text(text)


def decode_depth(codes: np.ndarray, camera: SileaneCamera) -> np.ndarray:
    """uint16 depth codes (H, W) to float32 metres: `z = clip_start + (clip_end - clip_start) * v/65535`.

    Code 65535 (no depth) becomes NaN.
    """
    z = camera.clip_start_m + (camera.clip_end_m - camera.clip_start_m) * (codes.astype(np.float64) / DEPTH_MAX_CODE)
    z[codes == DEPTH_MAX_CODE] = np.nan
    return z.astype(np.float32)


def encode_depth(depth_m: np.ndarray, camera: SileaneCamera) -> np.ndarray:
    """float depth (H, W) in metres to uint16 codes; NaN, non-positive and out-of-range depth become 65535.

    The largest valid code is 65534, so a valid depth never reads back as missing.
    """
    d = np.asarray(depth_m, dtype=np.float64)
    fraction = (d - camera.clip_start_m) / (camera.clip_end_m - camera.clip_start_m)
    valid = np.isfinite(d) & (d > 0) & (fraction >= 0) & (fraction <= 1)
    codes = np.full(d.shape, DEPTH_MAX_CODE, dtype=np.uint16)
    codes[valid] = np.minimum(np.rint(fraction[valid] * DEPTH_MAX_CODE), DEPTH_MAX_CODE - 1).astype(np.uint16)
    return codes


@dataclass(frozen=True)
class GroundTruthObject:
    """One entry of `gt/NAME.json`: world pose of the object and its visible fraction."""

    segmentation_id: int
    pose: Pose  # object frame -> world frame
    visible_fraction: float  # the file's `occlusion_rate`: share of the silhouette that is visible


def gt_object(path: Path, index: int, entry: object) -> GroundTruthObject:
    """Entry `index` of a gt json: `R` (3x3, row-major), `t` (3, metres), an integer
    `segmentation_id` and `occlusion_rate`, the visible fraction, a finite number in [0, 1]."""
    try:
        pose = Pose(
            np.array(entry["R"], dtype=np.float64).reshape(3, 3), np.array(entry["t"], dtype=np.float64).reshape(3)
        )
        segmentation_id, occlusion_rate = entry["segmentation_id"], entry["occlusion_rate"]
    except (TypeError, KeyError, ValueError) as exc:
        raise DatasetError(path, f"malformed ground-truth json, entry {index} ({type(exc).__name__}: {exc})") from None
    return GroundTruthObject(
        require_integer(path, f"entry {index}: segmentation_id", segmentation_id),
        pose,
        require_fraction(path, f"entry {index}: occlusion_rate (the visible fraction)", occlusion_rate),
    )


def read_gt_json(path: Path) -> list[GroundTruthObject]:
    """The objects of a gt json, a list of entries as `gt_object` reads them, each
    `segmentation_id` at most once; DatasetError naming the file otherwise."""
    path = Path(path)
    entries = read_json(path)
    if not isinstance(entries, list):
        raise DatasetError(path, "malformed ground-truth json: the top level is not a list")
    objects = [gt_object(path, index, entry) for index, entry in enumerate(entries)]
    repeated = sorted(i for i, n in Counter(o.segmentation_id for o in objects).items() if n > 1)
    if repeated:
        raise DatasetError(path, f"segmentation_id(s) {repeated} appear in more than one entry")
    return objects


def write_gt_json(path: Path, objects: list[GroundTruthObject]) -> None:
    entries = [
        {
            "R": o.pose.R.tolist(),
            "t": o.pose.t.tolist(),
            "segmentation_id": o.segmentation_id,
            "occlusion_rate": o.visible_fraction,
        }
        for o in objects
    ]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(entries, indent=1))


@dataclass(frozen=True)
class SileaneScene:
    """What a written scene consists of (the writer's input)."""

    name: str
    rgb: np.ndarray  # (H, W, 3) uint8 RGB
    depth_m: np.ndarray  # (H, W) metres, sensor-like, NaN = no depth
    depth_gt_m: np.ndarray  # (H, W) metres, ideal
    segmentation: np.ndarray  # (H, W) uint16 instance ids, 0 background
    objects: list[GroundTruthObject]


def write_scene(root: Path, scene: SileaneScene, camera: SileaneCamera) -> None:
    """Write one scene into a Siléane dataset folder (rgb, depth, depth_gt, segmentation, gt)."""
    root = Path(root)
    write_png(root / "rgb" / f"{scene.name}.PNG", scene.rgb)
    write_png(root / "depth" / f"{scene.name}.PNG", encode_depth(scene.depth_m, camera))
    write_png(root / "depth_gt" / f"{scene.name}.PNG", encode_depth(scene.depth_gt_m, camera))
    write_png(root / "segmentation" / f"{scene.name}.PNG", scene.segmentation.astype(np.uint16))
    write_gt_json(root / "gt" / f"{scene.name}.json", scene.objects)


def instances_from_segmentation(
    segmentation: np.ndarray, objects: list[GroundTruthObject] | None, seg_path: Path, gt_path: Path | None
) -> tuple[Instance, ...]:
    """One boolean mask per instance id of a 16-bit segmentation, checked against the gt json.

    Every id in the image must have a gt entry; every gt entry with a visible fraction
    above 0 must appear in the image (a fully hidden object may be absent).
    """
    ids = [int(i) for i in np.unique(segmentation) if i != 0]
    visible = None
    if objects is not None:
        visible = {o.segmentation_id: o.visible_fraction for o in objects}
        unknown = sorted(set(ids) - set(visible))
        if unknown:
            raise DatasetError(seg_path, f"segmentation id(s) {unknown} have no entry in {gt_path}")
        absent = sorted(i for i, f in visible.items() if f > 0 and i not in ids)
        if absent:
            raise DatasetError(
                gt_path, f"segmentation id(s) {absent} have a visible fraction > 0 but no pixel in {seg_path}"
            )
    return tuple(Instance(i, segmentation == i, None if visible is None else visible[i]) for i in ids)


class SileaneDataset:
    """Frames of one Siléane object folder (or single-frame folder), loaded lazily."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        require_folder(self.root)
        self.camera = read_camera_params(self.root / CAMERA_PARAMS_FILE)
        self.flat = not (self.root / "rgb").is_dir()
        if self.flat:
            if find_by_stem(self.root, "rgb") is None:
                raise DatasetError(self.root, "empty dataset: no rgb/ folder and no rgb.PNG")
            self.frame_ids = [self.root.name]
        else:
            # A scene with an rgb but no depth image, or the reverse, is listed and fails to load.
            depth = self.root / "depth"
            self.frame_ids = sorted(set(png_stems(self.root / "rgb")) | set(png_stems(depth) if depth.is_dir() else []))
            if not self.frame_ids:
                raise DatasetError(self.root / "rgb", "empty dataset: no PNG images")

    def __len__(self) -> int:
        return len(self.frame_ids)

    def __iter__(self) -> Iterator[Frame]:
        return (self.load(frame_id) for frame_id in self.frame_ids)

    def _png(self, kind: str, frame_id: str) -> Path | None:
        return find_by_stem(self.root, kind) if self.flat else find_by_stem(self.root / kind, frame_id)

    def _required_png(self, kind: str, frame_id: str) -> Path:
        path = self._png(kind, frame_id)
        if path is None:
            where = self.root / f"{kind}.PNG" if self.flat else self.root / kind / f"{frame_id}.PNG"
            raise DatasetError(where, f"scene '{frame_id}' has no {kind} image")
        return path

    def load(self, frame_id: str) -> Frame:
        intrinsics = self.camera.intrinsics
        rgb_path = self._required_png("rgb", frame_id)
        rgb = read_rgb(rgb_path)
        expected = (intrinsics.height, intrinsics.width)
        if rgb.shape[:2] != expected:
            raise DatasetError(
                rgb_path, f"image is {rgb.shape[1]}x{rgb.shape[0]}, camera_params.txt says {expected[1]}x{expected[0]}"
            )
        depth_path = self._required_png("depth", frame_id)
        depth_m = self._read_depth(depth_path, rgb_path, rgb.shape[:2])
        depth_gt_path = self._png("depth_gt", frame_id)
        depth_gt_m = None if depth_gt_path is None else self._read_depth(depth_gt_path, rgb_path, rgb.shape[:2])
        seg_path = self._png("segmentation", frame_id)
        instances = None
        if seg_path is not None:
            segmentation = read_single_channel(seg_path, (np.uint8, np.uint16))
            if segmentation.shape != rgb.shape[:2]:
                raise DatasetError(
                    seg_path, f"segmentation is {segmentation.shape[::-1]}, rgb {rgb_path.name} is {rgb.shape[1::-1]}"
                )
            gt_path = self._gt_path(frame_id)
            objects = read_gt_json(gt_path) if gt_path.exists() else None
            instances = instances_from_segmentation(
                segmentation, objects, seg_path, gt_path if objects is not None else None
            )
        return Frame(frame_id, rgb, depth_m, intrinsics, instances, depth_gt_m, self.camera.camera_to_world.matrix)

    def _read_depth(self, path: Path, rgb_path: Path, shape: tuple[int, int]) -> np.ndarray:
        codes = read_depth_png(path)
        if codes.shape != shape:
            raise DatasetError(
                path, f"depth is {codes.shape[1]}x{codes.shape[0]}, rgb {rgb_path.name} is {shape[1]}x{shape[0]}"
            )
        return decode_depth(codes, self.camera)

    def ground_truth(self, frame_id: str) -> list[GroundTruthObject]:
        """The gt json entries (poses, visible fractions) of a scene; [] when it has no gt json."""
        path = self._gt_path(frame_id)
        return read_gt_json(path) if path.exists() else []

    def _gt_path(self, frame_id: str) -> Path:
        """The gt json of a scene (it may not exist: a dataset without ground truth)."""
        return self.root / "gt.json" if self.flat else self.root / "gt" / f"{frame_id}.json"
