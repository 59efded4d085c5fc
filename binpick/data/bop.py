"""The BOP dataset format (bop.felk.cvut.cz; bop_toolkit's `docs/bop_datasets_format.md`): reading a split, writing one.

Layout of a BOP dataset (`dataset=bop dataset.root=<dataset>/<split>`, e.g. `icbin/test`):
- `<split>/<scene id, 6 digits>/`, one folder per scene:
  - `scene_camera.json`: `{"<im_id>": {"cam_K": [fx, 0, cx, 0, fy, cy, 0, 0, 1] (3x3 row-major,
    pixels), "depth_scale": millimetres per depth unit, "cam_R_w2c": [9 numbers] (optional,
    3x3 row-major), "cam_t_w2c": [3 numbers] (optional, mm)}}`, the images of the scene;
  - `scene_gt.json` (optional: no ground truth without it): `{"<im_id>": [{"obj_id",
    "cam_R_m2c": [9], "cam_t_m2c": [3] (mm)}, ...]}`, the pose of each object (model -> camera);
  - `scene_gt_info.json` (optional: visible fractions unknown without it): `{"<im_id>":
    [{"visib_fract", "px_count_all", "px_count_visib", "px_count_valid", "bbox_obj",
    "bbox_visib"}, ...]}`, one entry per entry of scene_gt.json (only `visib_fract` is read);
  - each of the three may be gzip-compressed instead (`scene_camera.json.gz`, ...; `scene_file`),
    never both;
  - `rgb/<im_id:06d>.png` (or .jpg, .tif) or `gray/...`: 8-bit colour or intensity;
  - `depth/<im_id:06d>.png` (or .tif): uint16, value * depth_scale = millimetres, 0 = no depth;
  - `mask/<im_id:06d>_<gt index:06d>.png`: each object's full silhouette (not read);
    `mask_visib/...`: its visible part, 0 or 255;
- `<dataset>/models/obj_<obj_id:06d>.ply`: the meshes in millimetres, and `models_info.json`
  (their sizes and diameters, mm; not read); `<dataset>/camera.json`: the sensor (not read).

What `BopDataset` makes of it: frame ids `<scene:06d>_<im_id:06d>` (`000001_000003`), scene by
scene and image by image; depth in metres, NaN where the image holds 0; the pinhole intrinsics
of `cam_K` (no skew) with the image's size; `camera_to_world` the inverse of (`cam_R_w2c`,
`cam_t_w2c` in metres) where given, else None. Instance `i + 1` is the entry `i` of
scene_gt.json: its `mask_visib` mask and its `visib_fract` (None without scene_gt_info.json);
an entry whose visible mask is empty (a hidden object) has no instance, as in the Siléane
loader. `ground_truth(frame_id)` gives every entry's object -> camera and object -> world
poses (`BopObject`), `mesh(obj_id)` its mesh in metres. Every problem with the files is a
DatasetError naming the file.

The writer (`BopSceneWriter`, `write_dataset_files`; the generator's `synth.format=bop`) writes
that layout with depth at DEPTH_SCALE_MM, the scene_gt_info entries as bop_toolkit's
`calc_gt_info.py` computes them (px_count_all counts the silhouette beyond the image's edges
too; boxes are (x, y, x_max - x, y_max - y), [-1, -1, -1, -1] when empty) and the meshes in mm.
"""

import json
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binpick.core.errors import DatasetError
from binpick.core.frame import Frame, Instance, Intrinsics
from binpick.data.checks import (
    checked_intrinsics,
    require_depth_unit,
    require_finite,
    require_folder,
    require_fraction,
    require_positive,
    require_positive_integer,
    require_rotation,
)
from binpick.data.images import (
    depth_from_units,
    find_by_stem,
    read_depth_png,
    read_rgb,
    read_single_channel,
    write_png,
)
from binpick.data.mesh import Pose, TriangleMesh, read_ply, write_ply
from binpick.data.textfiles import GZIP_SUFFIX, read_json

SCENE_CAMERA_FILE = "scene_camera.json"
CAM_MODEL_KEY, PROJECTION_KEY = (
    "cam_model",
    "projection_model_type",
)  # BOP24's camera model (HOT3D), beside or for cam_K
SCENE_GT_FILE = "scene_gt.json"
SCENE_GT_INFO_FILE = "scene_gt_info.json"
CAMERA_FILE = "camera.json"  # beside the splits
MODELS_FOLDER = "models"  # beside the splits
MODELS_INFO_FILE = "models_info.json"
SCENE_FOLDER = re.compile(r"[0-9]{6}")
IMAGE_ID = re.compile(r"[0-9]+")
IMAGE_FOLDERS = ("rgb", "gray")
IMAGE_SUFFIXES = (
    ".png",
    ".jpg",
    ".jpeg",
    ".tif",
    ".tiff",
)  # BOP's colour and intensity images (PBR sets: .jpg; ITODD: .tif)
DEPTH_SUFFIXES = (".png", ".tif", ".tiff")
MM_PER_M = 1000.0
DEPTH_SCALE_MM = 0.1  # the writer's depth unit, as T-LESS and YCB-V store depth: depth up to 6.5535 m, 0.05 mm rounding
MAX_DEPTH_CODE = 65535
# Largest |R^T R - I| entry of a BOP rotation: the files store rotations rounded to a few
# decimals, so the capture loader's 1e-6 would refuse real datasets.
ROTATION_TOLERANCE = 1e-4
CAM_K_KEYS = ("image width", "image height", "cam_K[0] (fx)", "cam_K[4] (fy)", "cam_K[2] (cx)", "cam_K[5] (cy)")
EMPTY_BOX = [-1, -1, -1, -1]  # bop_toolkit's box of an empty mask
# A scene's ground truth as read: scene_gt.json (`read_scene_gt`), scene_gt_info.json (`read_scene_gt_info`) or None.
_SceneGroundTruth = tuple[dict[int, list[tuple[int, Pose]]], dict[int, list[float]] | None]


# ---------------------------------------------------------------- reading the JSON files


@dataclass(frozen=True)
class BopCamera:
    """One image's entry of scene_camera.json: pinhole intrinsics (pixels), depth unit and camera pose."""

    fx: float
    fy: float
    cx: float
    cy: float
    depth_scale_mm: float  # millimetres per depth unit
    camera_to_world: Pose | None  # the inverse of (cam_R_w2c, cam_t_w2c), metres; None when not given


@dataclass(frozen=True)
class BopObject:
    """One ground-truth object of an image: its entry of scene_gt.json (and of scene_gt_info.json)."""

    instance_id: int  # its index in scene_gt.json + 1: the id of its Instance in the frame
    obj_id: int  # its mesh: BopDataset.mesh(obj_id)
    object_to_camera: Pose  # model frame -> camera frame, metres
    object_to_world: Pose | None  # camera_to_world @ object_to_camera; None when the image has no camera pose
    visible_fraction: float | None  # visib_fract; None without scene_gt_info.json


def _numbers(path: Path, key: str, value: object, count: int) -> np.ndarray:
    """`value` as (count,) float64 when it is a list of `count` finite numbers; else DatasetError naming `key`."""
    if not isinstance(value, list) or len(value) != count:
        raise DatasetError(path, f"{key} must be a list of {count} numbers, got {value!r}")
    return np.array([require_finite(path, f"{key}[{i}]", v) for i, v in enumerate(value)])


def _pose(path: Path, where: str, entry: dict, key_r: str, key_t: str) -> Pose:
    """The rigid transform of `entry[key_r]`, a rotation (9 numbers, row-major), and
    `entry[key_t]`, a translation (3 numbers, mm), with t in metres; DatasetError saying `where`."""
    rotation = _numbers(path, f"{where}: {key_r}", entry[key_r], 9).reshape(3, 3)
    require_rotation(path, f"{where}: {key_r}", rotation, ROTATION_TOLERANCE)
    return Pose(rotation, _numbers(path, f"{where}: {key_t}", entry[key_t], 3) / MM_PER_M)


def _entries_by_image(path: Path) -> dict[int, object]:
    """The top-level JSON object of a scene file, keyed by image id: DatasetError unless its keys
    are non-negative integers, each image once."""
    data = read_json(path)
    if not isinstance(data, dict):
        raise DatasetError(path, "expected a JSON object keyed by image id")
    bad = [key for key in data if not IMAGE_ID.fullmatch(key)]
    if bad:
        raise DatasetError(path, f"key(s) {', '.join(map(repr, bad[:5]))} are not image ids (integers >= 0)")
    entries = {int(key): value for key, value in data.items()}
    if len(entries) != len(data):
        raise DatasetError(path, "an image id is given twice (with and without leading zeros)")
    return entries


def _object_with_keys(path: Path, where: str, entry: object, keys: tuple[str, ...]) -> dict:
    """`entry` when it is a JSON object holding `keys`; else DatasetError saying `where`."""
    if not isinstance(entry, dict):
        raise DatasetError(path, f"{where}: expected a JSON object with the keys {', '.join(keys)}, got {entry!r}")
    missing = [key for key in keys if key not in entry]
    if missing:
        raise DatasetError(path, f"{where}: missing key(s): {', '.join(missing)}")
    return entry


def _entry_lists(path: Path, keys: tuple[str, ...]) -> dict[int, list[tuple[str, dict]]]:
    """Per image id, the (where, entry) of each entry of a scene_gt(_info).json list, each a JSON
    object holding `keys`."""
    lists = {}
    for im_id, entries in _entries_by_image(path).items():
        if not isinstance(entries, list):
            raise DatasetError(path, f"image {im_id}: expected a list of ground-truth entries, got {entries!r}")
        wheres = [f"image {im_id}, entry {index}" for index in range(len(entries))]
        lists[im_id] = [(where, _object_with_keys(path, where, entry, keys)) for where, entry in zip(wheres, entries)]
    return lists


def _camera_entry(path: Path, im_id: int, entry: object) -> BopCamera:
    """One image's entry of scene_camera.json (module docstring), checked."""
    where = f"image {im_id}"
    if isinstance(entry, dict) and CAM_MODEL_KEY in entry:
        model = entry[CAM_MODEL_KEY]
        projection = model.get(PROJECTION_KEY) if isinstance(model, dict) else None
        if "pinhole" not in str(projection).lower():
            raise DatasetError(
                path,
                f"{where}: the camera is a {CAM_MODEL_KEY} of projection {projection!r}, not a pinhole camera: "
                "the loader reads pinhole cameras (cam_K); undistort the images to one first",
            )
        if "cam_K" not in entry:
            raise DatasetError(path, f"{where}: a pinhole {CAM_MODEL_KEY} without cam_K: give its matrix as cam_K")
    entry = _object_with_keys(path, where, entry, ("cam_K", "depth_scale"))
    k = _numbers(path, f"{where}: cam_K", entry["cam_K"], 9)
    if k[1] != 0 or k[3] != 0 or k[6] != 0 or k[7] != 0 or k[8] != 1:
        raise DatasetError(
            path, f"{where}: cam_K must be a pinhole matrix [fx, 0, cx, 0, fy, cy, 0, 0, 1] (no skew), got {k.tolist()}"
        )
    given = [key for key in ("cam_R_w2c", "cam_t_w2c") if key in entry]
    if len(given) == 1:
        raise DatasetError(
            path, f"{where}: {given[0]} is given without {({'cam_R_w2c', 'cam_t_w2c'} - set(given)).pop()}"
        )
    pose = _pose(path, where, entry, "cam_R_w2c", "cam_t_w2c") if given else None
    return BopCamera(
        require_positive(path, f"{where}: {CAM_K_KEYS[2]}", k[0]),
        require_positive(path, f"{where}: {CAM_K_KEYS[3]}", k[4]),
        float(k[2]),
        float(k[5]),
        require_depth_unit(path, f"{where}: depth_scale", entry["depth_scale"], "mm"),
        None if pose is None else pose.inverse(),
    )


def read_scene_camera(path: Path) -> dict[int, BopCamera]:
    """The cameras of a scene_camera.json by image id, sorted; DatasetError naming the file and the image."""
    return {im_id: _camera_entry(path, im_id, entry) for im_id, entry in sorted(_entries_by_image(path).items())}


def read_scene_gt(path: Path) -> dict[int, list[tuple[int, Pose]]]:
    """Per image id, the (obj_id, object -> camera pose in metres) of each entry of a scene_gt.json."""
    return {
        im_id: [
            (
                require_positive_integer(path, f"{where}: obj_id", entry["obj_id"]),
                _pose(path, where, entry, "cam_R_m2c", "cam_t_m2c"),
            )
            for where, entry in entries
        ]
        for im_id, entries in _entry_lists(path, ("obj_id", "cam_R_m2c", "cam_t_m2c")).items()
    }


def read_scene_gt_info(path: Path) -> dict[int, list[float]]:
    """Per image id, the visible fraction (`visib_fract`, in [0, 1]) of each entry of a scene_gt_info.json."""
    return {
        im_id: [require_fraction(path, f"{where}: visib_fract", entry["visib_fract"]) for where, entry in entries]
        for im_id, entries in _entry_lists(path, ("visib_fract",)).items()
    }


# ---------------------------------------------------------------- the dataset


def scene_file(folder: Path, name: str) -> Path | None:
    """The scene file `name` of a scene folder: `folder/name` or its gzip-compressed
    `folder/name.gz`, whichever exists; None when neither does; DatasetError when both do."""
    plain, packed = folder / name, folder / (name + GZIP_SUFFIX)
    if plain.is_file() and packed.is_file():
        raise DatasetError(plain, f"both {name} and {packed.name} are present (they may differ): remove one")
    return next((path for path in (plain, packed) if path.is_file()), None)


def frame_name(scene_id: int, im_id: int) -> str:
    """The frame id of image `im_id` of scene `scene_id`: `<scene:06d>_<im_id:06d>`."""
    return f"{scene_id:06d}_{im_id:06d}"


class BopDataset:
    """Frames of a BOP split folder (every scene, or those of `scenes`), loaded lazily, and the meshes of its
    objects in `models` (by default the `models/` folder beside the split; module docstring)."""

    def __init__(self, root: str | Path, scenes: Sequence[int] = (), models: str | Path | None = None) -> None:
        self.root = Path(root)
        require_folder(self.root)
        if scene_file(self.root, SCENE_CAMERA_FILE) is not None:
            raise DatasetError(
                self.root,
                f"is a BOP scene folder (it holds {SCENE_CAMERA_FILE}): give the split "
                f"folder that holds it, {self.root.parent}, and pick scenes with dataset.scenes",
            )
        self.models = Path(models) if models is not None else self.root.parent / MODELS_FOLDER  # BOP's layout
        available = sorted(int(p.name) for p in self.root.iterdir() if p.is_dir() and SCENE_FOLDER.fullmatch(p.name))
        if not available:
            splits = sorted(p.name for p in self.root.iterdir() if p.is_dir() and p.name != MODELS_FOLDER)
            hint = (
                f" (a BOP dataset folder: give one of its splits, {', '.join(splits)})"
                if (self.root / MODELS_FOLDER).is_dir()
                else ""
            )
            raise DatasetError(self.root, f"not a BOP split folder: it holds no scene folder (a 6-digit name){hint}")
        for scene in scenes:
            if scene not in available:
                raise DatasetError(
                    self.scene_folder(scene),
                    f"scene {scene} of dataset.scenes is not in the split (its scenes: {available})",
                )
        self.cameras = {
            scene: read_scene_camera(
                scene_file(self.scene_folder(scene), SCENE_CAMERA_FILE) or self.scene_folder(scene) / SCENE_CAMERA_FILE
            )
            for scene in (sorted(scenes) or available)
        }
        self._images = {
            frame_name(scene, im_id): (scene, im_id) for scene, cameras in self.cameras.items() for im_id in cameras
        }
        self.frame_ids = list(self._images)
        if not self.frame_ids:
            raise DatasetError(self.root, "empty dataset: the scene_camera.json files list no image")
        self._ground_truth: dict[int, _SceneGroundTruth | None] = {}
        self._meshes: dict[int, TriangleMesh] = {}

    def __len__(self) -> int:
        return len(self.frame_ids)

    def __iter__(self) -> Iterator[Frame]:
        return (self.load(frame_id) for frame_id in self.frame_ids)

    def scene_folder(self, scene: int) -> Path:
        return self.root / f"{scene:06d}"

    def _image(self, frame_id: str) -> tuple[int, int]:
        """(scene id, image id) of a frame id."""
        if frame_id not in self._images:
            raise DatasetError(
                self.root,
                f"no frame {frame_id!r} in the dataset (frame ids are <scene>_<image>, e.g. {self.frame_ids[0]})",
            )
        return self._images[frame_id]

    def load(self, frame_id: str) -> Frame:
        scene, im_id = self._image(frame_id)
        folder, camera, stem = self.scene_folder(scene), self.cameras[scene][im_id], f"{im_id:06d}"
        image_path = next(
            (
                path
                for path in (find_by_stem(folder / name, stem, IMAGE_SUFFIXES) for name in IMAGE_FOLDERS)
                if path is not None
            ),
            None,
        )
        if image_path is None:
            raise DatasetError(
                folder / "rgb" / f"{stem}.png",
                f"image {im_id} of scene {scene} has no rgb or gray image ({', '.join(IMAGE_SUFFIXES)})",
            )
        rgb = read_rgb(image_path)
        height, width = rgb.shape[:2]
        values = dict(zip(CAM_K_KEYS, (width, height, camera.fx, camera.fy, camera.cx, camera.cy)))
        intrinsics = checked_intrinsics(image_path, values, CAM_K_KEYS)
        depth_path = find_by_stem(folder / "depth", stem, DEPTH_SUFFIXES)
        if depth_path is None:
            raise DatasetError(folder / "depth" / f"{stem}.png", f"image {im_id} of scene {scene} has no depth image")
        codes = read_depth_png(depth_path)
        if codes.shape != rgb.shape[:2]:
            raise DatasetError(
                depth_path,
                f"depth is {codes.shape[1]}x{codes.shape[0]}, {image_path.parent.name}/"
                f"{image_path.name} is {width}x{height}",
            )
        depth_m = depth_from_units(codes, camera.depth_scale_mm / MM_PER_M)
        instances = self._instances(scene, im_id, image_path, rgb.shape[:2])
        pose = None if camera.camera_to_world is None else camera.camera_to_world.matrix
        return Frame(frame_id, rgb, depth_m, intrinsics, instances, camera_to_world=pose, scene_id=f"{scene:06d}")

    def _instances(
        self, scene: int, im_id: int, image_path: Path, shape: tuple[int, int]
    ) -> tuple[Instance, ...] | None:
        """The instances of an image (module docstring); None when its scene has no scene_gt.json."""
        objects = self._objects(scene, im_id)
        if objects is None:
            return None
        instances = []
        for obj in objects:
            path = self.scene_folder(scene) / "mask_visib" / f"{im_id:06d}_{obj.instance_id - 1:06d}.png"
            visible = read_single_channel(path, np.uint8)
            if visible.shape != shape:
                raise DatasetError(
                    path,
                    f"mask is {visible.shape[1]}x{visible.shape[0]}, {image_path.parent.name}/"
                    f"{image_path.name} is {shape[1]}x{shape[0]}",
                )
            if visible.any():
                instances.append(Instance(obj.instance_id, visible > 0, obj.visible_fraction))
            elif obj.visible_fraction:
                raise DatasetError(
                    path,
                    f"the mask is empty, but {SCENE_GT_INFO_FILE} gives the object a visible "
                    f"fraction of {obj.visible_fraction}",
                )
        return tuple(instances)

    def _scene_ground_truth(self, scene: int) -> _SceneGroundTruth | None:
        """(scene_gt.json, scene_gt_info.json or None) of a scene as read, once; None without scene_gt.json."""
        if scene not in self._ground_truth:
            gt_path, info_path = (scene_file(self.scene_folder(scene), n) for n in (SCENE_GT_FILE, SCENE_GT_INFO_FILE))
            self._ground_truth[scene] = (
                None
                if gt_path is None
                else (read_scene_gt(gt_path), None if info_path is None else read_scene_gt_info(info_path))
            )
        return self._ground_truth[scene]

    def _objects(self, scene: int, im_id: int) -> list[BopObject] | None:
        """The ground-truth objects of an image, in scene_gt.json order; None when its scene has no scene_gt.json."""
        ground_truth = self._scene_ground_truth(scene)
        if ground_truth is None:
            return None
        gt, info = ground_truth
        folder = self.scene_folder(scene)
        if im_id not in gt:
            raise DatasetError(
                scene_file(folder, SCENE_GT_FILE), f"no entry for image {im_id} ({SCENE_CAMERA_FILE} lists it)"
            )
        if info is not None and len(info.get(im_id, [])) != len(gt[im_id]):
            raise DatasetError(
                scene_file(folder, SCENE_GT_INFO_FILE),
                f"image {im_id} has {len(info.get(im_id, []))} entries, {SCENE_GT_FILE} has {len(gt[im_id])}",
            )
        camera_to_world = self.cameras[scene][im_id].camera_to_world
        return [
            BopObject(
                index + 1,
                obj_id,
                pose,
                None if camera_to_world is None else camera_to_world @ pose,
                None if info is None else info[im_id][index],
            )
            for index, (obj_id, pose) in enumerate(gt[im_id])
        ]

    def ground_truth(self, frame_id: str) -> list[BopObject]:
        """The ground-truth objects of a frame (poses, visible fractions), hidden ones included; [] when its
        scene has no scene_gt.json. The BOP counterpart of `SileaneDataset.ground_truth`."""
        return self._objects(*self._image(frame_id)) or []

    def mesh(self, obj_id: int) -> TriangleMesh:
        """The mesh of object `obj_id` (`models/obj_<obj_id:06d>.ply` beside the split, mm),
        vertices (N, 3) in metres."""
        if obj_id not in self._meshes:
            mesh = read_ply(self.models / f"obj_{obj_id:06d}.ply")
            self._meshes[obj_id] = TriangleMesh(mesh.vertices / MM_PER_M, mesh.faces)
        return self._meshes[obj_id]


# ---------------------------------------------------------------- writing


@dataclass(frozen=True)
class BopAnnotation:
    """One ground-truth object of an image to write."""

    obj_id: int
    object_to_camera: Pose  # metres
    visible_mask: np.ndarray  # (H, W) bool, its visible pixels (mask_visib/)
    full_mask: np.ndarray  # (H, W) bool, its whole silhouette's pixels in the image (mask/)
    full_pixel_count: int  # its whole silhouette's pixels, those beyond the image's edges included (px_count_all)
    full_box: list[int]  # bbox_obj: `bounding_box` of the whole silhouette, which may reach beyond the image


@dataclass(frozen=True)
class BopImage:
    """One image of a scene to write."""

    rgb: np.ndarray  # (H, W, 3) uint8 RGB
    depth_m: np.ndarray  # (H, W) metres, NaN = no depth
    intrinsics: Intrinsics
    camera_to_world: Pose | None  # metres
    objects: list[BopAnnotation]


def bounding_box(mask: np.ndarray, origin_uv: tuple[int, int] = (0, 0)) -> list[int]:
    """[x, y, x_max - x, y_max - y] pixels of the True pixels of `mask` (H, W) bool whose pixel
    (0, 0) is the image pixel `origin_uv` = (u, v), as bop_toolkit's `calc_2d_bbox` gives it;
    EMPTY_BOX when there is none."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return list(EMPTY_BOX)
    return [int(cols[0]) + origin_uv[0], int(rows[0]) + origin_uv[1], int(cols[-1] - cols[0]), int(rows[-1] - rows[0])]


def _depth_codes(depth_m: np.ndarray) -> np.ndarray:
    """uint16 codes (H, W) of depth (H, W) metres at DEPTH_SCALE_MM; NaN and depth <= 0 become 0 (no depth).

    Raises ValueError when a depth is beyond what 16 bits hold at that unit (6.5535 m).
    """
    d = np.asarray(depth_m, dtype=np.float64)
    codes = np.rint(np.where(np.isfinite(d) & (d > 0), d, 0.0) * MM_PER_M / DEPTH_SCALE_MM)
    if codes.max(initial=0) > MAX_DEPTH_CODE:
        raise ValueError(
            f"depth up to {np.nanmax(d):.4f} m is beyond the {MAX_DEPTH_CODE * DEPTH_SCALE_MM / MM_PER_M} m "
            f"that BOP's uint16 depth holds at {DEPTH_SCALE_MM} mm per unit"
        )
    return codes.astype(np.uint16)


def _pose_json(pose: Pose, key_r: str, key_t: str) -> dict[str, list[float]]:
    """A pose as BOP stores it: rotation row-major, translation in millimetres."""
    return {key_r: pose.R.reshape(-1).tolist(), key_t: (pose.t * MM_PER_M).tolist()}


def _gt_info_json(annotation: BopAnnotation, depth_codes: np.ndarray) -> dict:
    """An object's entry of scene_gt_info.json, as bop_toolkit's calc_gt_info.py computes it."""
    visible = int(annotation.visible_mask.sum())
    return {
        "bbox_obj": annotation.full_box,
        "bbox_visib": bounding_box(annotation.visible_mask),
        "px_count_all": annotation.full_pixel_count,
        "px_count_valid": int((annotation.full_mask & (depth_codes > 0)).sum()),
        "px_count_visib": visible,
        "visib_fract": min(1.0, visible / annotation.full_pixel_count) if annotation.full_pixel_count else 0.0,
    }


class BopSceneWriter:
    """Writes one scene folder of a BOP split image by image (`add`); `finish` writes its JSON files."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.camera: dict[str, dict] = {}
        self.gt: dict[str, list[dict]] = {}
        self.gt_info: dict[str, list[dict]] = {}

    def add(self, im_id: int, image: BopImage) -> None:
        """Write image `im_id`'s rgb, depth and masks, and keep its JSON entries for `finish`."""
        stem = f"{im_id:06d}"
        codes = _depth_codes(image.depth_m)
        write_png(self.folder / "rgb" / f"{stem}.png", image.rgb)
        write_png(self.folder / "depth" / f"{stem}.png", codes)
        for index, annotation in enumerate(image.objects):
            write_png(self.folder / "mask" / f"{stem}_{index:06d}.png", annotation.full_mask.astype(np.uint8) * 255)
            write_png(
                self.folder / "mask_visib" / f"{stem}_{index:06d}.png", annotation.visible_mask.astype(np.uint8) * 255
            )
        k = image.intrinsics
        self.camera[str(im_id)] = {
            "cam_K": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
            "depth_scale": DEPTH_SCALE_MM,
        }
        if image.camera_to_world is not None:
            self.camera[str(im_id)] |= _pose_json(image.camera_to_world.inverse(), "cam_R_w2c", "cam_t_w2c")
        self.gt[str(im_id)] = [
            {"obj_id": a.obj_id, **_pose_json(a.object_to_camera, "cam_R_m2c", "cam_t_m2c")} for a in image.objects
        ]
        self.gt_info[str(im_id)] = [_gt_info_json(a, codes) for a in image.objects]

    def finish(self) -> None:
        """Write scene_camera.json, scene_gt.json and scene_gt_info.json of the images added."""
        self.folder.mkdir(parents=True, exist_ok=True)
        for name, content in (
            (SCENE_CAMERA_FILE, self.camera),
            (SCENE_GT_FILE, self.gt),
            (SCENE_GT_INFO_FILE, self.gt_info),
        ):
            (self.folder / name).write_text(json.dumps(content, indent=1))


def write_dataset_files(root: Path, intrinsics: Intrinsics, meshes: dict[int, TriangleMesh]) -> None:
    """The files of a BOP dataset beside its splits: `camera.json` (the sensor) and `models/`
    (`obj_<obj_id:06d>.ply` of each mesh, given in metres, written in mm, and `models_info.json`:
    per object its diameter, the largest distance between two vertices, and its bounding box, mm)."""
    root = Path(root)
    info = {}
    for obj_id, mesh in meshes.items():
        vertices = mesh.vertices * MM_PER_M
        write_ply(root / MODELS_FOLDER / f"obj_{obj_id:06d}.ply", TriangleMesh(vertices, mesh.faces))
        low, size = vertices.min(axis=0), vertices.max(axis=0) - vertices.min(axis=0)
        diameter = max(float(np.linalg.norm(vertices - vertex, axis=1).max()) for vertex in vertices)
        info[str(obj_id)] = {
            "diameter": diameter,
            **{f"min_{a}": float(v) for a, v in zip("xyz", low)},
            **{f"size_{a}": float(v) for a, v in zip("xyz", size)},
        }
    (root / MODELS_FOLDER / MODELS_INFO_FILE).write_text(json.dumps(info, indent=1))
    camera = {
        "cx": intrinsics.cx,
        "cy": intrinsics.cy,
        "depth_scale": DEPTH_SCALE_MM,
        "fx": intrinsics.fx,
        "fy": intrinsics.fy,
        "height": intrinsics.height,
        "width": intrinsics.width,
    }
    (root / CAMERA_FILE).write_text(json.dumps(camera, indent=1))
