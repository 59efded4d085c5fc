"""Synthetic bricks-in-a-bin scenes: pybullet physics and CPU rendering, Siléane or BOP format output.

World frame: z up, origin at the centre of the bin floor's top face, bin walls parallel
to x and y. A random number of identical bricks (a block with vertical circular
through-holes, `brick_mesh`) is dropped in a clustered pile into the bin and simulated
until it rests; one fixed camera (the same for every scene, as `camera_params.txt` is one
file per dataset) looks down on it. Each scene varies the pile, the colours and the
lighting. Per scene the tiny renderer gives RGB, z-buffer depth and body segmentation;
each brick's full (unoccluded) silhouette comes from rendering it alone in a second
physics client, in a crop window of the same camera so that its pixels are sampled
exactly like the scene's.

Output (`synth.format`): `sileane` writes the Siléane object folder that
`dataset=synthetic_bricks` reads; `bop` writes the same scenes as a BOP dataset
(binpick/data/bop.py), `camera.json`, `models/obj_000001.ply` (the brick, mm) with
`models_info.json`, and one split `test/` of one scene `000001` whose image `i` is scene
`i`: the camera is static, so, as BOP stores its static-sensor sets (MVTec ITODD: one
scene, every image another arrangement of objects), every pile is an image of that one
scene (frame ids `000001_000000`, ...). Its `mask/` holds each brick's full silhouette,
its depth is at 0.1 mm per unit (`bop.DEPTH_SCALE_MM`); it has no ideal depth (BOP has
none). Read it with `dataset=bop dataset.root=<out_dir>/test`. In either format the folder also
holds `generator.json`, the settings it was generated with (`synth`, GENERATOR_SETTINGS_FILE):
the stages that rebuild its scenes (trials, episodes, the cell shift) depend on that file and
check it against their own `synth` (`require_generated_with`).

Camera conventions (the Siléane format): the camera frame is x right, y down,
z forward; `p_world = R_cam p_cam + location`. pybullet's OpenGL camera looks along -z
with y up: it is our camera frame turned half a turn about x. Pixel (u, v) is sampled at
its integer coordinates (`Intrinsics.project` of a point gives its exact position).
"""

import json
import logging
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import pybullet as p
from tqdm import tqdm

from binpick.core.config import SynthConfig
from binpick.core.errors import DatasetError
from binpick.core.frame import Frame, Instance, Intrinsics
from binpick.data.bop import (
    CAMERA_FILE,
    MODELS_FOLDER,
    BopAnnotation,
    BopImage,
    BopSceneWriter,
    bounding_box,
    write_dataset_files,
)
from binpick.data.mesh import Pose, TriangleMesh, matrix_to_quaternion_xyzw, quaternion_wxyz_to_matrix, write_ply
from binpick.data.sileane import (
    CAMERA_PARAMS_FILE,
    MESH_FILE,
    GroundTruthObject,
    SileaneCamera,
    SileaneScene,
    decode_depth,
    encode_depth,
    write_camera_params,
    write_scene,
)
from binpick.data.textfiles import read_json

logger = logging.getLogger(__name__)

OBJECT_NAME = "brick"
BOP_SPLIT = "test"  # the split folder synth.format=bop writes
BOP_SCENE_ID = 1  # its one scene (module docstring)
BRICK_OBJ_ID = 1  # the brick's BOP object id: models/obj_000001.ply
GENERATOR_SETTINGS_FILE = "generator.json"
DATASET_ENTRIES = {
    GENERATOR_SETTINGS_FILE,
    "rgb",
    "depth",
    "depth_gt",
    "segmentation",
    "gt",
    CAMERA_PARAMS_FILE,
    MESH_FILE,  # what the output
    CAMERA_FILE,
    MODELS_FOLDER,
    BOP_SPLIT,
}  # folder holds, in either format
SCENARIO = 0
HOLE_SEGMENTS = 24  # polygon sides of a hole (before the cell corners' rays are added)
WALL_THICKNESS_M = 0.02
BASE_THICKNESS_M = 0.01  # bin floor plate; the table top lies this far below the bin floor
TIME_STEP_S = 1.0 / 240.0  # the physics step, seconds (pybullet's default); the pick trial steps by it too
GRAVITY_M_S2 = 9.81
STEPS_PER_DROP = 36  # physics steps between two bricks of the pile
SETTLE_CHECK_STEPS = 24  # steps between two rest checks
SETTLE_MAX_STEPS = 720
MAX_DROP_WAVES = 4  # drop rounds to replace bricks that left the bin or the view
REST_SPEED_M_S = 0.01
REST_SPIN_RAD_S = 0.1
BRICK_MASS_KG = 0.4
HEAP_SPREAD_M = 0.025  # standard deviation of drop positions around their heap's centre
DROP_CLEARANCE_M = 0.03  # gap between a dropped brick's bounding sphere and the pile top
RESTING_FACE_PROBABILITIES = (0.6, 0.3, 0.1)  # drop near lying on the holed face, the long side, the end
DROP_TILT_DEG = 20.0
FRICTION = 0.6
RGB_NOISE_SIGMA = 2.0  # Gaussian image noise, 8-bit levels
FAR_AWAY_M = 100.0  # the silhouette client's brick waits here, out of every view
RENDER_NEAR_M, RENDER_FAR_M = 0.1, 5.0  # z-buffer range; the tiny renderer's shadow pass reuses it ...
LIGHT_DISTANCE_M = 3.5  # ... and casts correct shadows only with the light this far inside it


# ---------------------------------------------------------------- brick mesh


def _hole_angles(half_x_m: float, half_y_m: float) -> np.ndarray:
    """Sorted ray angles (K,) in radians in [0, 2 pi): `HOLE_SEGMENTS` uniform ones and the cell's 4 corners.

    The set is symmetric under angle -> pi - angle, so neighbouring cells' rays meet their
    shared edge at the same points.
    """
    corner = np.arctan2(half_y_m, half_x_m)
    uniform = 2 * np.pi * np.arange(HOLE_SEGMENTS) / HOLE_SEGMENTS
    corners = np.array([corner, np.pi - corner, np.pi + corner, 2 * np.pi - corner])
    return np.unique(np.round(np.concatenate([uniform, corners]), 12))


def _ray_to_rectangle(angles: np.ndarray, half_x_m: float, half_y_m: float) -> np.ndarray:
    """Points (K, 2) where rays from a rectangle's centre at `angles` leave the rectangle."""
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore"):
        t = np.minimum(half_x_m / np.abs(c), half_y_m / np.abs(s))
    points = np.stack([t * c, t * s], axis=1)
    return np.clip(points, [-half_x_m, -half_y_m], [half_x_m, half_y_m])  # corners exact


class _MeshBuilder:
    """Collects triangles and welds vertices that coincide (to 1e-9 m)."""

    def __init__(self) -> None:
        self.index: dict[tuple[float, float, float], int] = {}
        self.faces: list[tuple[int, int, int]] = []

    def vertex(self, xyz: np.ndarray) -> int:
        key = tuple(float(v) for v in np.round(xyz, 9) + 0.0)  # + 0.0 turns -0.0 into 0.0
        return self.index.setdefault(key, len(self.index))

    def quad(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> None:
        """Two triangles of the quad a b c d (counter-clockwise seen from the side the normal points to)."""
        ia, ib, ic, id_ = (self.vertex(v) for v in (a, b, c, d))
        self.faces += [(ia, ib, ic), (ia, ic, id_)]

    def mesh(self) -> TriangleMesh:
        return TriangleMesh(np.array(list(self.index), dtype=np.float64), np.array(self.faces, dtype=np.int64))


def brick_mesh(size_m: list[float], n_holes: int, hole_radius_m: float) -> TriangleMesh:
    """Closed, outward-oriented triangle mesh of a block with vertical circular through-holes.

    The block spans `[-s/2, s/2]` on each axis for `size_m = (sx, sy, sz)` metres (object
    frame = block centre). The top face is split into `n_holes` cells along x, each with a
    centred hole of radius `hole_radius_m`; the ring between a hole and its cell is
    triangulated by rays at common angles that include the cell's corners.
    """
    sx, sy, sz = size_m
    cell_half_x, half_y, half_z = sx / n_holes / 2, sy / 2, sz / 2
    if not 0 < hole_radius_m < min(cell_half_x, half_y):
        raise ValueError(f"hole radius {hole_radius_m} m does not fit a {2 * cell_half_x} x {sy} m cell")
    angles = _hole_angles(cell_half_x, half_y)
    ring = _ray_to_rectangle(angles, cell_half_x, half_y)  # (K, 2) relative to the cell centre
    circle = hole_radius_m * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    builder = _MeshBuilder()
    up, down = np.array([0, 0, half_z]), np.array([0, 0, -half_z])
    boundary: list[np.ndarray] = []  # outer rim points (x, y) of the top face
    for i in range(n_holes):
        centre = np.array([-sx / 2 + (2 * i + 1) * cell_half_x, 0.0])
        c3 = np.column_stack([circle + centre, np.zeros(len(angles))])
        r3 = np.column_stack([ring + centre, np.zeros(len(angles))])
        for j in range(len(angles)):
            k = (j + 1) % len(angles)
            builder.quad(c3[j] + up, r3[j] + up, r3[k] + up, c3[k] + up)  # top, normal +z
            builder.quad(c3[j] + down, c3[k] + down, r3[k] + down, r3[j] + down)  # bottom, normal -z
            builder.quad(c3[k] + down, c3[j] + down, c3[j] + up, c3[k] + up)  # hole wall, normal to the axis
        outer = (np.abs(ring[:, 1]) >= half_y - 1e-12) | (i == 0) & (ring[:, 0] <= -cell_half_x + 1e-12)
        outer |= (i == n_holes - 1) & (ring[:, 0] >= cell_half_x - 1e-12)
        boundary += list((ring + centre)[outer])
    rim = _counter_clockwise_unique(np.array(boundary))
    for a, b in zip(rim, np.roll(rim, -1, axis=0)):
        a3, b3 = np.append(a, 0.0), np.append(b, 0.0)
        builder.quad(a3 + down, b3 + down, b3 + up, a3 + up)  # outer wall, normal outwards
    return builder.mesh()


def _counter_clockwise_unique(points_xy: np.ndarray) -> np.ndarray:
    """Distinct points (N, 2) on a centred rectangle's outline, ordered counter-clockwise by angle."""
    unique = np.unique(np.round(points_xy, 9) + 0.0, axis=0)
    return unique[np.argsort(np.arctan2(unique[:, 1], unique[:, 0]))]


def _flat_shaded(mesh: TriangleMesh) -> tuple[list[list[float]], list[list[float]], list[int]]:
    """pybullet visual-shape arrays with one vertex per triangle corner and the face normal on it."""
    corners = mesh.vertices[mesh.faces]  # (M, 3, 3)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return (
        corners.reshape(-1, 3).tolist(),
        np.repeat(normals, 3, axis=0).tolist(),
        list(range(3 * len(mesh.faces))),
    )


# ---------------------------------------------------------------- camera


def dataset_camera(config: SynthConfig) -> SileaneCamera:
    """The dataset's one camera: down-looking (rotation (0, 1, 0, 0)) turned `camera_tilt_deg` about world x."""
    half = np.radians(config.camera_tilt_deg) / 2
    tilt = np.array([np.cos(half), np.sin(half), 0.0, 0.0])  # about world x
    rotation = _quaternion_product(tilt, np.array([0.0, 1.0, 0.0, 0.0]))
    intrinsics = Intrinsics(
        config.width, config.height, config.focal_px, config.focal_px, (config.width - 1) / 2, (config.height - 1) / 2
    )
    near, far = config.clip_m
    return SileaneCamera(intrinsics, near, far, np.array(config.camera_location_m, dtype=np.float64), rotation)


def _quaternion_product(a_wxyz: np.ndarray, b_wxyz: np.ndarray) -> np.ndarray:
    """Hamilton product a * b (4,) of (w, x, y, z) quaternions: rotation b first, then a."""
    aw, ax, ay, az = a_wxyz
    bw, bx, by, bz = b_wxyz
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def view_matrix(camera_to_world: Pose) -> list[float]:
    """pybullet view matrix (16 floats, column-major): world -> OpenGL camera (x right, y up, z backwards)."""
    gl_to_world = np.eye(4)
    gl_to_world[:3, :3] = camera_to_world.R @ np.diag([1.0, -1.0, -1.0])
    gl_to_world[:3, 3] = camera_to_world.t
    return np.linalg.inv(gl_to_world).flatten(order="F").tolist()


def projection_matrix(intrinsics: Intrinsics, near_m: float, far_m: float) -> list[float]:
    """pybullet projection matrix (16 floats, column-major) of pinhole intrinsics.

    The tiny renderer samples pixel column i at window x = i and image row v at window
    y = H - 1 - v, so pixel (u, v) sees exactly the points that `intrinsics.project` maps to (u, v).
    """
    k, w, h = intrinsics, intrinsics.width, intrinsics.height
    m = np.zeros((4, 4))
    m[0, 0], m[0, 2] = 2 * k.fx / w, 1 - 2 * k.cx / w
    m[1, 1], m[1, 2] = 2 * k.fy / h, 2 * (k.cy + 1) / h - 1
    m[2, 2], m[2, 3] = -(far_m + near_m) / (far_m - near_m), -2 * far_m * near_m / (far_m - near_m)
    m[3, 2] = -1.0
    return m.flatten(order="F").tolist()


def metric_depth(depth_buffer: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """z-buffer values (H, W) in [0, 1] to depth along the optical axis (H, W) float32 metres; NaN at the far plane."""
    d = np.asarray(depth_buffer, dtype=np.float64)
    z = far_m * near_m / (far_m - (far_m - near_m) * d)
    z[d >= 1.0] = np.nan
    return z.astype(np.float32)


def crop_intrinsics(intrinsics: Intrinsics, box: tuple[int, int, int, int]) -> Intrinsics:
    """Intrinsics of the sub-image `box` = (u0, v0, width, height) pixels: same sampling, shifted origin."""
    u0, v0, w, h = box
    return Intrinsics(w, h, intrinsics.fx, intrinsics.fy, intrinsics.cx - u0, intrinsics.cy - v0)


# ---------------------------------------------------------------- depth sensor model


def noisy_depth(
    depth_gt_m: np.ndarray, rgb: np.ndarray, intrinsics: Intrinsics, config: SynthConfig, rng: np.random.Generator
) -> np.ndarray:
    """Sensor-like depth (H, W) float32 metres from ideal depth (H, W) metres (NaN = none) and
    the rendered colour image `rgb` (H, W, 3) uint8 before its noise.

    Every model (`config.depth_sensor`): Gaussian noise with sigma `a + b z^2`; no depth (NaN)
    on depth discontinuities larger than `config.edge_jump_m` (2 pixels wide, dilated by 0-1
    pixel), in up to `config.dropout_blobs` random elliptic blobs, and where the noise took it
    out of the clip range `config.clip_m` (which the Siléane depth PNG cannot hold: both output
    formats hold the same depth). "kinect" also loses the projector's shadow beside each depth
    step (`projector_shadow`), "realsense" the hardest surfaces for an active stereo sensor until
    `config.dropout_share` of the image has no depth (`hard_surfaces`).
    """
    z = depth_gt_m.astype(np.float64)
    sigma = config.noise_sigma_m + config.noise_sigma_quadratic_per_m * np.nan_to_num(z) ** 2
    noisy = z + sigma * rng.standard_normal(z.shape)
    missing = _depth_edges(z, config.edge_jump_m)
    radius = int(rng.integers(0, 2))
    missing = cv2.dilate(missing.astype(np.uint8), np.ones((2 * radius + 1, 2 * radius + 1), np.uint8)) > 0
    missing |= _dropout_blobs(z.shape, int(rng.integers(0, config.dropout_blobs + 1)), rng)
    if config.depth_sensor == "kinect":
        missing |= projector_shadow(z, intrinsics.fx, config.projector_baseline_m)
    elif config.depth_sensor == "realsense":
        missing |= hard_surfaces(z, rgb, intrinsics, missing, config.dropout_share, rng)
    noisy[missing] = np.nan
    noisy = noisy.astype(np.float32)
    stored = noisy.astype(np.float64)  # compared as sileane.encode_depth compares it
    with np.errstate(invalid="ignore"):
        noisy[~((stored >= config.clip_m[0]) & (stored <= config.clip_m[1]))] = np.nan
    return noisy


def projector_shadow(depth_m: np.ndarray, fx_px: float, baseline_m: float) -> np.ndarray:
    """(H, W) bool: the pixels a structured-light projector `baseline_m` to the camera's right
    (along image x) does not light, so that a Kinect-like sensor has no depth there: a surface
    point whose projector ray passes a nearer point. A pixel (u, z) lies at `u - fx b / z` in
    the projector's image; it is shadowed when a pixel to its right lies further left there.
    The band beside a step from z_far to z_near is `fx b (1/z_near - 1/z_far)` pixels wide, on
    the far surface. Pixels without depth (NaN) neither cast nor take a shadow."""
    known = np.isfinite(depth_m)
    columns = np.arange(depth_m.shape[1], dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        projected = np.where(known, columns - fx_px * baseline_m / depth_m, np.inf)
    nearest_right = np.full_like(projected, np.inf)
    nearest_right[:, :-1] = np.minimum.accumulate(projected[:, :0:-1], axis=1)[:, ::-1]
    return known & (projected > nearest_right)


def hard_surfaces(
    depth_m: np.ndarray,
    rgb: np.ndarray,
    intrinsics: Intrinsics,
    missing: np.ndarray,
    share: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """(H, W) bool: the pixels an active stereo sensor (RealSense-like) loses beyond `missing`,
    so that `share` of the image lacks depth in all (none when `missing` already holds that
    many): those of highest difficulty, the sum of darkness (1 - luminance), shine (luminance
    above 0.85 of full scale, scaled to [0, 1]), obliqueness (2 (1 - cos) of the angle between
    the surface normal, from the ideal depth's gradient, and the optical axis) and a smooth
    random field (standard deviation 0.5, 16-pixel cells) that makes the losses patchy."""
    h, w = depth_m.shape
    needed = int(round(share * h * w)) - int(missing.sum())
    field = cv2.resize(rng.standard_normal((-(-h // 16), -(-w // 16))), (w, h), interpolation=cv2.INTER_CUBIC)
    if needed <= 0:
        return np.zeros((h, w), dtype=bool)
    luminance = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float64) / 255.0
    z = np.where(np.isfinite(depth_m), depth_m, np.nanmax(depth_m) if np.isfinite(depth_m).any() else 1.0)
    dz_dv, dz_du = np.gradient(z)
    slope_x, slope_y = dz_du * intrinsics.fx / z, dz_dv * intrinsics.fy / z  # metres of depth per metre across
    cosine = 1.0 / np.sqrt(1.0 + slope_x**2 + slope_y**2)
    difficulty = (1.0 - luminance) + np.clip((luminance - 0.85) / 0.15, 0.0, 1.0) + 2.0 * (1.0 - cosine) + 0.5 * field
    difficulty[missing] = -np.inf
    lost = np.zeros(h * w, dtype=bool)
    lost[np.argpartition(-difficulty.ravel(), needed - 1)[:needed]] = True
    return lost.reshape(h, w) & ~missing


def _depth_edges(depth_m: np.ndarray, jump_m: float) -> np.ndarray:
    """(H, W) bool: pixels with a 4-neighbour whose depth differs by more than `jump_m` (or is NaN)."""
    z = np.where(np.isfinite(depth_m), depth_m, np.inf)
    edges = np.zeros(z.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        dx = ~(np.abs(np.diff(z, axis=1)) <= jump_m)
        dy = ~(np.abs(np.diff(z, axis=0)) <= jump_m)
    edges[:, 1:] |= dx
    edges[:, :-1] |= dx
    edges[1:, :] |= dy
    edges[:-1, :] |= dy
    return edges


def _dropout_blobs(shape: tuple[int, int], n_blobs: int, rng: np.random.Generator) -> np.ndarray:
    """(H, W) bool mask of `n_blobs` random filled ellipses of 3-20 pixel half-axes."""
    mask = np.zeros(shape, dtype=np.uint8)
    for _ in range(n_blobs):
        centre = (int(rng.integers(0, shape[1])), int(rng.integers(0, shape[0])))
        axes = (int(rng.integers(3, 21)), int(rng.integers(3, 21)))
        cv2.ellipse(mask, centre, axes, float(rng.uniform(0, 180)), 0, 360, 1, thickness=-1)
    return mask > 0


# ---------------------------------------------------------------- physics scene


def _random_rgb(
    rng: np.random.Generator, hue: float, saturation: tuple[float, float], value: tuple[float, float]
) -> np.ndarray:
    """An RGB colour (3,) in [0, 1] of the given hue (turns) and random saturation and value in the ranges."""
    hsv = np.rint([[[hue % 1.0 * 180, rng.uniform(*saturation) * 255, rng.uniform(*value) * 255]]]) % [180, 256, 256]
    return cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2RGB)[0, 0] / 255.0


def _add_box(client: int, half_extents_m: list[float], position_m: list[float], rgb: np.ndarray) -> int:
    """A static box body; returns its pybullet body id."""
    collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=half_extents_m, physicsClientId=client)
    visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half_extents_m, rgbaColor=[*rgb, 1.0], physicsClientId=client)
    body = p.createMultiBody(0.0, collision, visual, position_m, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=FRICTION, physicsClientId=client)
    return body


def build_bin(client: int, config: SynthConfig, rng: np.random.Generator, brick_hue: float) -> None:
    """Table, bin floor plate and four walls (static). The bin's hue keeps away from the bricks' hue."""
    ix, iy = (s / 2 for s in config.bin_inner_size_m)
    h, t = config.bin_wall_height_m, WALL_THICKNESS_M
    bin_hue = brick_hue + rng.uniform(*config.bin_hue_offset)
    wall_rgb = _random_rgb(rng, bin_hue, (0.15, 0.6), (0.35, 0.8))
    floor_rgb = np.clip(wall_rgb * rng.uniform(0.8, 1.0), 0, 1)
    table_rgb = _random_rgb(rng, rng.uniform(), (0.0, 0.2), (0.2, 0.6))
    _add_box(client, [3.0, 3.0, 0.01], [0, 0, -BASE_THICKNESS_M - 0.01], table_rgb)
    _add_box(client, [ix + t, iy + t, BASE_THICKNESS_M / 2], [0, 0, -BASE_THICKNESS_M / 2], floor_rgb)
    for sign in (-1.0, 1.0):
        _add_box(client, [ix + 2 * t, t / 2, h / 2], [0, sign * (iy + t / 2), h / 2], wall_rgb)
        _add_box(client, [t / 2, iy, h / 2], [sign * (ix + t / 2), 0, h / 2], wall_rgb)


def brick_collision_shape(client: int, config: SynthConfig) -> int:
    """The bricks' collision shape: their bounding box (the holes are visual only)."""
    return p.createCollisionShape(p.GEOM_BOX, halfExtents=[s / 2 for s in config.brick_size_m], physicsClientId=client)


def _drop_orientation_xyzw(rng: np.random.Generator) -> list[float]:
    """A random drop orientation as a pybullet (x, y, z, w) quaternion.

    The brick starts near one of its resting poses (on its holed face, its long side or its
    end, with probabilities `RESTING_FACE_PROBABILITIES`, either way up), tilted by a random
    angle of `DROP_TILT_DEG` standard deviation about a random horizontal axis and turned
    about the vertical by a uniformly random angle.
    """
    face = rng.choice(3, p=RESTING_FACE_PROBABILITIES)
    rest = [np.eye(3), _axis_angle([1.0, 0.0, 0.0], np.pi / 2), _axis_angle([0.0, 1.0, 0.0], np.pi / 2)][face]
    flip = _axis_angle([1.0, 0.0, 0.0], np.pi * rng.integers(2))
    axis_angle = rng.uniform(0, 2 * np.pi)
    tilt = _axis_angle([np.cos(axis_angle), np.sin(axis_angle), 0.0], np.radians(rng.normal(0.0, DROP_TILT_DEG)))
    yaw = _axis_angle([0.0, 0.0, 1.0], rng.uniform(0, 2 * np.pi))
    return list(matrix_to_quaternion_xyzw(yaw @ tilt @ rest @ flip))


def _axis_angle(axis: list[float], angle_rad: float) -> np.ndarray:
    """Rotation matrix (3, 3) of `angle_rad` about the unit vector `axis`."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1 - np.cos(angle_rad)) * k @ k


def _drop_brick(
    client: int,
    config: SynthConfig,
    shapes: tuple[int, int],
    heaps_xy: np.ndarray,
    bodies: list[int],
    rng: np.random.Generator,
) -> int:
    """Drop one brick near a random heap centre (heaps_xy: (K, 2) metres) onto the pile of `bodies`; returns its id.

    It starts in a random orientation (`_drop_orientation_xyzw`) `DROP_CLEARANCE_M` above
    the top of the pile, at a position drawn around the heap centre and kept clear of the
    walls, and falls for `STEPS_PER_DROP` steps. `shapes` = (collision, visual) shape ids.
    """
    ix, iy = (s / 2 - max(config.brick_size_m) / 2 - 0.01 for s in config.bin_inner_size_m)
    xy = np.clip(heaps_xy[rng.integers(len(heaps_xy))] + rng.normal(0.0, HEAP_SPREAD_M, 2), [-ix, -iy], [ix, iy])
    top = max([p.getAABB(b, physicsClientId=client)[1][2] for b in bodies], default=0.0)
    position = [float(xy[0]), float(xy[1]), top + max(config.brick_size_m) / 2 + DROP_CLEARANCE_M]
    collision, visual = shapes
    body = p.createMultiBody(
        BRICK_MASS_KG, collision, visual, position, _drop_orientation_xyzw(rng), physicsClientId=client
    )
    p.changeDynamics(body, -1, lateralFriction=FRICTION, physicsClientId=client)
    for _ in range(STEPS_PER_DROP):
        p.stepSimulation(physicsClientId=client)
    return body


def _pile(
    client: int,
    config: SynthConfig,
    n_bricks: int,
    shapes: tuple[int, int],
    keep: Callable[[int], bool],
    rng: np.random.Generator,
) -> list[int]:
    """Body ids of a settled pile of `n_bricks` bricks that all pass `keep` (in the bin and in view).

    Bricks fall one by one (`_drop_brick`) onto 1 heap, 2 from 7 bricks on, whose centres
    are kept clear of the walls; after the pile settles, bricks failing `keep` are removed and replaced by new drops, in
    at most `MAX_DROP_WAVES` waves (the pile may end with fewer bricks if the last wave loses some).
    """
    ix, iy = (s / 2 - max(config.brick_size_m) / 2 - 0.01 for s in config.bin_inner_size_m)
    heaps_xy = rng.uniform([-ix, -iy], [ix, iy], size=(1 + n_bricks // 7, 2))
    bodies: list[int] = []
    for _ in range(MAX_DROP_WAVES):
        while len(bodies) < n_bricks:
            bodies.append(_drop_brick(client, config, shapes, heaps_xy, bodies, rng))
        settle(client, bodies)
        lost = [b for b in bodies if not keep(b)]
        if not lost:
            return bodies
        for body in lost:
            p.removeBody(body, physicsClientId=client)
        bodies = [b for b in bodies if b not in lost]
    settle(client, bodies)
    logger.warning("pile has %d of %d bricks after %d drop waves", len(bodies), n_bricks, MAX_DROP_WAVES)
    return bodies


def settle(client: int, bodies: list[int]) -> None:
    """Step until every body rests (speed and spin below thresholds) or `SETTLE_MAX_STEPS` passed."""
    for _ in range(SETTLE_MAX_STEPS // SETTLE_CHECK_STEPS):
        for _ in range(SETTLE_CHECK_STEPS):
            p.stepSimulation(physicsClientId=client)
        velocities = [p.getBaseVelocity(b, physicsClientId=client) for b in bodies]
        if all(np.linalg.norm(v) < REST_SPEED_M_S and np.linalg.norm(w) < REST_SPIN_RAD_S for v, w in velocities):
            return


def _body_pose(client: int, body: int) -> Pose:
    """Object -> world pose of a body (its frame is the mesh frame)."""
    position, q_xyzw = p.getBasePositionAndOrientation(body, physicsClientId=client)
    x, y, z, w = q_xyzw
    return Pose(quaternion_wxyz_to_matrix(np.array([w, x, y, z])), np.array(position, dtype=np.float64))


def _inside_bin(mesh: TriangleMesh, pose: Pose, config: SynthConfig) -> bool:
    """Whether every mesh vertex lies within the bin's inner walls (1 mm tolerance), at any height."""
    points = pose.apply(mesh.vertices)
    ix, iy = (s / 2 + 0.001 for s in config.bin_inner_size_m)
    return bool(np.all(np.abs(points[:, 0]) <= ix) and np.all(np.abs(points[:, 1]) <= iy))


# ---------------------------------------------------------------- rendering


@dataclass(frozen=True)
class _Render:
    """One tiny-renderer image."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth_m: np.ndarray  # (H, W) float32 metres, NaN = nothing before the far plane
    body_ids: np.ndarray  # (H, W) int32 pybullet body id, -1 = nothing


def _render(client: int, camera: SileaneCamera, intrinsics: Intrinsics, lighting: dict, shadow: bool) -> _Render:
    """Tiny-renderer image of the client's bodies seen by `camera` through `intrinsics`.

    Depth outside the camera's clip range (what the depth PNGs can hold) is NaN.
    """
    _, _, rgba, depth, seg = p.getCameraImage(
        intrinsics.width,
        intrinsics.height,
        viewMatrix=view_matrix(camera.camera_to_world),
        projectionMatrix=projection_matrix(intrinsics, RENDER_NEAR_M, RENDER_FAR_M),
        renderer=p.ER_TINY_RENDERER,
        shadow=int(shadow),
        physicsClientId=client,
        **lighting,
    )
    shape = (intrinsics.height, intrinsics.width)
    depth_m = metric_depth(np.reshape(depth, shape), RENDER_NEAR_M, RENDER_FAR_M)
    with np.errstate(invalid="ignore"):
        depth_m[~((depth_m >= camera.clip_start_m) & (depth_m <= camera.clip_end_m))] = np.nan
    return _Render(
        np.reshape(np.asarray(rgba, dtype=np.uint8), (*shape, 4))[:, :, :3],
        depth_m,
        np.reshape(np.asarray(seg, dtype=np.int32), shape),
    )


def _random_lighting(rng: np.random.Generator, scale: float) -> dict:
    """getCameraImage lighting keywords: direction from the upper hemisphere, tint, coefficients
    (the ambient and diffuse ones times `scale`, the brightness)."""
    azimuth, elevation = rng.uniform(0, 2 * np.pi), rng.uniform(np.radians(40), np.radians(85))
    direction = [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)]
    return {
        "lightDirection": direction,
        "lightColor": rng.uniform(0.85, 1.0, 3).tolist(),
        "lightDistance": LIGHT_DISTANCE_M,
        "lightAmbientCoeff": float(rng.uniform(0.35, 0.6)) * scale,
        "lightDiffuseCoeff": float(rng.uniform(0.35, 0.65)) * scale,
        "lightSpecularCoeff": float(rng.uniform(0.0, 0.15)),
    }


@dataclass(frozen=True)
class _Silhouette:
    """A brick's full (unoccluded) silhouette in the camera's image."""

    mask: np.ndarray  # (H, W) bool, its pixels inside the image
    pixel_count: int  # all its pixels, those beyond the image's edges included
    box: list[int]  # `bop.bounding_box` of all its pixels, image coordinates (it may reach beyond the image)


class _SilhouetteRenderer:
    """A second physics client with one brick: renders a posed brick alone, in a crop window."""

    def __init__(self, mesh: TriangleMesh, camera: SileaneCamera) -> None:
        self.mesh, self.camera = mesh, camera
        self.client = p.connect(p.DIRECT)
        vertices, normals, indices = _flat_shaded(mesh)
        visual = p.createVisualShape(
            p.GEOM_MESH, vertices=vertices, normals=normals, indices=indices, physicsClientId=self.client
        )
        self.body = p.createMultiBody(0.0, -1, visual, [FAR_AWAY_M, FAR_AWAY_M, 0.0], physicsClientId=self.client)

    def close(self) -> None:
        p.disconnect(self.client)

    def silhouette(self, pose: Pose) -> _Silhouette:
        """The full silhouette of the brick at `pose` (object -> world), rendered in a window
        around its projection that holds all of it."""
        k = self.camera.intrinsics
        uv = k.project(self.camera.camera_to_world.inverse().apply(pose.apply(self.mesh.vertices)))
        u0, v0 = np.floor(uv.min(axis=0)).astype(int) - 1
        u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + 2
        box = (int(u0), int(v0), int(u1 - u0), int(v1 - v0))
        x, y, z, w = matrix_to_quaternion_xyzw(pose.R)
        p.resetBasePositionAndOrientation(self.body, pose.t.tolist(), [x, y, z, w], physicsClientId=self.client)
        window = _render(self.client, self.camera, crop_intrinsics(k, box), {}, shadow=False).body_ids == self.body
        p.resetBasePositionAndOrientation(
            self.body, [FAR_AWAY_M, FAR_AWAY_M, 0.0], [0, 0, 0, 1], physicsClientId=self.client
        )
        mask = np.zeros((k.height, k.width), dtype=bool)
        top, left, bottom, right = (
            max(0, box[1]),
            max(0, box[0]),
            min(k.height, box[1] + box[3]),
            min(k.width, box[0] + box[2]),
        )
        if bottom > top and right > left:
            mask[top:bottom, left:right] = window[top - box[1] : bottom - box[1], left - box[0] : right - box[0]]
        return _Silhouette(mask, int(window.sum()), bounding_box(window, (box[0], box[1])))


# ---------------------------------------------------------------- scenes and dataset


def scene_name(index: int) -> str:
    """Siléane scene name (object, scenario, index), e.g. `brick_0_007`."""
    return f"{OBJECT_NAME}_{SCENARIO}_{index:03d}"


@dataclass
class LiveScene:
    """A generated scene still in its physics client: it can be rendered again after its bodies
    were moved or removed (the bin-clearing episodes, binpick/trial/episodes.py)."""

    name: str
    index: int  # the scene's index (its name's last field)
    config: SynthConfig
    client: int
    silhouettes: _SilhouetteRenderer  # holds the mesh and the camera
    segmentation_ids: dict[int, int]  # body id -> segmentation id, of the bodies still in the scene
    lighting: dict  # the scene's lighting (getCameraImage keywords)
    rng: (
        np.random.Generator
    )  # the scene's random stream as the build left it: the dataset's frame draws its noise from it
    owns_silhouettes: bool  # `close` closes the silhouette client too

    def close(self) -> None:
        p.disconnect(self.client)
        if self.owns_silhouettes:
            self.silhouettes.close()


def build_scene(config: SynthConfig, index: int, silhouettes: _SilhouetteRenderer | None = None) -> LiveScene:
    """Simulate scene `index` (bin, pile, colours, lighting) in a new physics client; its
    randomness comes from (config.seed, index) only. Without `silhouettes` (the dataset's
    silhouette client) the scene makes and owns one."""
    owns = silhouettes is None
    if silhouettes is None:
        silhouettes = _SilhouetteRenderer(
            brick_mesh(config.brick_size_m, config.n_holes, config.hole_radius_m), dataset_camera(config)
        )
    mesh = silhouettes.mesh
    rng = np.random.default_rng([config.seed, index])
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -GRAVITY_M_S2, physicsClientId=client)
    p.setTimeStep(TIME_STEP_S, physicsClientId=client)
    brick_hue = rng.uniform()
    build_bin(client, config, rng, brick_hue)
    vertices, normals, indices = _flat_shaded(mesh)
    visual = p.createVisualShape(
        p.GEOM_MESH, vertices=vertices, normals=normals, indices=indices, physicsClientId=client
    )
    collision = brick_collision_shape(client, config)

    def in_bin_and_view(body: int) -> bool:
        pose = _body_pose(client, body)
        return _inside_bin(mesh, pose, config) and bool(silhouettes.silhouette(pose).mask.any())

    n_bricks = int(rng.integers(config.min_bricks, config.max_bricks + 1))
    bodies = _pile(client, config, n_bricks, (collision, visual), in_bin_and_view, rng)
    brick_rgb = _random_rgb(rng, brick_hue, (0.35, 0.8), (0.45, 0.9))
    for body in bodies:
        rgb = np.clip(brick_rgb * rng.uniform(0.92, 1.08, 3), 0, 1)
        p.changeVisualShape(body, -1, rgbaColor=[*rgb, 1.0], physicsClientId=client)
    return LiveScene(
        scene_name(index),
        index,
        config,
        client,
        silhouettes,
        {body: segmentation_id for segmentation_id, body in enumerate(bodies, start=1)},
        _random_lighting(rng, config.light_scale),
        rng,
        owns,
    )


def render_scene(live: LiveScene, noise: np.random.Generator) -> tuple[SileaneScene, list[_Silhouette]]:
    """The scene as the camera sees it now, and the full silhouette of each of its objects (in
    the order of `objects`); sensor noise drawn from `noise` (the dataset's frame: `live.rng`)."""
    camera = live.silhouettes.camera
    render = _render(live.client, camera, camera.intrinsics, live.lighting, shadow=True)
    segmentation = np.zeros(render.body_ids.shape, dtype=np.uint16)
    objects, full = [], []
    for body, segmentation_id in live.segmentation_ids.items():
        pose = _body_pose(live.client, body)
        full.append(live.silhouettes.silhouette(pose))
        visible = render.body_ids == body
        segmentation[visible] = segmentation_id
        objects.append(GroundTruthObject(segmentation_id, pose, min(1.0, float(visible.sum()) / full[-1].pixel_count)))
    rgb_noise = noise.normal(0.0, RGB_NOISE_SIGMA, render.rgb.shape)
    rgb = np.clip(render.rgb + rgb_noise, 0, 255).astype(np.uint8)
    depth = noisy_depth(render.depth_m, render.rgb, camera.intrinsics, live.config, noise)
    return SileaneScene(live.name, rgb, depth, render.depth_m, segmentation, objects), full


def scene_frame(live: LiveScene, scene: SileaneScene, frame_id: str) -> Frame:
    """A rendered scene as `SileaneDataset.load` reads it once written (depth through the PNG encoding)."""
    camera = live.silhouettes.camera
    instances = tuple(
        Instance(o.segmentation_id, scene.segmentation == o.segmentation_id, o.visible_fraction)
        for o in scene.objects
        if (scene.segmentation == o.segmentation_id).any()
    )
    return Frame(
        frame_id,
        scene.rgb,
        decode_depth(encode_depth(scene.depth_m, camera), camera),
        camera.intrinsics,
        instances,
        decode_depth(encode_depth(scene.depth_gt_m, camera), camera),
        camera.camera_to_world.matrix,
    )


def _generate_scene(
    config: SynthConfig, index: int, silhouettes: _SilhouetteRenderer
) -> tuple[SileaneScene, list[_Silhouette]]:
    """Simulate and render scene `index` (`build_scene`, `render_scene`)."""
    live = build_scene(config, index, silhouettes)
    try:
        return render_scene(live, live.rng)
    finally:
        live.close()


def _bop_image(scene: SileaneScene, silhouettes: list[_Silhouette], camera: SileaneCamera) -> BopImage:
    """A generated scene as an image of a BOP scene: object -> camera poses, visible masks and full silhouettes."""
    world_to_camera = camera.camera_to_world.inverse()
    objects = [
        BopAnnotation(
            BRICK_OBJ_ID,
            world_to_camera @ o.pose,
            scene.segmentation == o.segmentation_id,
            silhouette.mask,
            silhouette.pixel_count,
            silhouette.box,
        )
        for o, silhouette in zip(scene.objects, silhouettes)
    ]
    return BopImage(scene.rgb, scene.depth_m, camera.intrinsics, camera.camera_to_world, objects)


def generator_settings_json(config: SynthConfig) -> str:
    """The text of GENERATOR_SETTINGS_FILE for `config`: every setting, in the schema's order."""
    return json.dumps(asdict(config), indent=1) + "\n"


def require_generated_with(config: SynthConfig) -> None:
    """DatasetError unless `config.out_dir` holds the dataset `config` generates (its
    GENERATOR_SETTINGS_FILE says so): a stage that rebuilds the generator's scenes from
    `config` then rebuilds the scenes of that folder."""
    path = Path(config.out_dir) / GENERATOR_SETTINGS_FILE
    on_file, settings = read_json(path), json.loads(generator_settings_json(config))
    if on_file != settings:
        keys = settings.keys() | (on_file.keys() if isinstance(on_file, dict) else set())
        differ = sorted(k for k in keys if not isinstance(on_file, dict) or on_file.get(k) != settings.get(k))
        raise DatasetError(
            path,
            f"the folder was generated with other synth settings ({', '.join(differ)}): "
            "run the synth stage first (dvc repro synth)",
        )


def _clear_dataset_folder(out_dir: Path) -> None:
    """Create `out_dir` empty; delete a previous dataset there, refuse to delete anything else."""
    if out_dir.exists():
        foreign = sorted(p.name for p in out_dir.iterdir() if p.name not in DATASET_ENTRIES)
        if foreign:
            raise ValueError(
                f"{out_dir}: not deleting a folder that holds more than a synthetic dataset: {', '.join(foreign)}"
            )
        shutil.rmtree(out_dir)
    out_dir.mkdir(parents=True)


def generate_dataset(config: SynthConfig, out_dir: Path) -> dict[str, int]:
    """Write `config.n_scenes` scenes to `out_dir` in the format `config.format`: a Siléane
    folder (the scenes, `camera_params.txt` and `mesh.ply`) or a BOP dataset (module docstring).

    The folder's previous content (a dataset written earlier, in either format) is deleted
    first; a folder holding anything else is refused. Returns the number of bricks per
    (Siléane) scene name.
    """
    out_dir = Path(out_dir)
    _clear_dataset_folder(out_dir)
    mesh = brick_mesh(config.brick_size_m, config.n_holes, config.hole_radius_m)
    camera = dataset_camera(config)
    bop = BopSceneWriter(out_dir / BOP_SPLIT / f"{BOP_SCENE_ID:06d}") if config.format == "bop" else None
    if bop is None:
        write_ply(out_dir / MESH_FILE, mesh)
        write_camera_params(out_dir / CAMERA_PARAMS_FILE, camera)
    else:
        write_dataset_files(out_dir, camera.intrinsics, {BRICK_OBJ_ID: mesh})
    silhouettes = _SilhouetteRenderer(mesh, camera)
    counts: dict[str, int] = {}
    try:
        for index in tqdm(range(config.n_scenes), desc="synth scenes", unit="scene"):
            scene, full = _generate_scene(config, index, silhouettes)
            if bop is None:
                write_scene(out_dir, scene, camera)
            else:
                bop.add(index, _bop_image(scene, full, camera))
            counts[scene.name] = len(scene.objects)
    finally:
        silhouettes.close()
    if bop is not None:
        bop.finish()
    (out_dir / GENERATOR_SETTINGS_FILE).write_text(generator_settings_json(config))
    logger.info("wrote %d scenes with %d bricks in all to %s", len(counts), sum(counts.values()), out_dir)
    return counts
