"""Where a suction gripper goes on a mask: the pick pose, from the frame's depth alone.

For a mask M of a frame (depth D in metres along z, camera frame x right, y down, z forward):
1. Surface part: where on M a cup can seal, a planar face of M, on top. On the depth
   median-filtered over MEDIAN_PX pixels (sensor noise), M's valid-depth pixels are
   back-projected; the plane with the most of them within `surface_tolerance_mm` (RANSAC:
   RANSAC_ROUNDS planes through three points of a fixed-seed sample of RANSAC_POINTS), refitted
   by least squares on those, takes every pixel of M within the tolerance, and of these the
   largest 4-connected part is the first face. The same on what the faces so far leave gives
   the next, up to MAX_FACES faces of at least `min_plane_points` pixels each. The surface is
   the nearest face (lowest median depth) on which the plane-fit disc fits (a pixel at least
   `disc_radius_mm` from the face's outline, at the face's depth), else the first face. A merge
   of two objects keeps one of them, the one on top where the cup fits on it (the object a
   pick lifts without dragging the other); the floor seen through a hole of the object, its
   walls and a neighbour's sliver drop out.
2. Contact pixel: of the surface part, the pixel farthest from its outline (which includes
   the mask's outline, depth holes and whatever is off the plane; OpenCV's exact L2 distance transform),
   the most reachable, most surely on-object point (on a ridge of equally far pixels, its
   middle).
3. Plane fit over a disc of the object's own pixels around it: the surface part's pixels
   within `disc_radius_mm` (converted to pixels at the contact's depth: r_px = r * fx / z),
   back-projected to 3-D. Least squares (SVD of the centred points) on the points of a
   plausible depth (within the robust band below of the disc's median depth), then up to
   `REFIT_ROUNDS` refits on the inliers: points whose signed distance to the plane lies
   within max(OUTLIER_MADS * 1.4826 * MAD, MIN_OUTLIER_TOLERANCE_M) of the median distance
   (MAD: median absolute deviation), so flying pixels at depth edges and sensor outliers
   do not tilt the normal.
4. The contact point is where the contact pixel's ray meets the plane (metres, camera
   frame); the normal is the plane's, turned towards the camera; the approach vector is
   its opposite (the gripper moves along it onto the surface). Flatness is the RMS
   distance of the inliers to the plane, in millimetres: a suction cup seals on a small
   value.
5. With the camera pose (`Frame.camera_to_world`), the same point and vectors in the world
   frame.

A mask with fewer than `min_plane_points` valid-depth pixels (in its surface part, in the
disc, or plane inliers) gets no pose, with the reason (`NoPose`).
"""

from dataclasses import asdict, dataclass

import cv2
import numpy as np

from binpick.core.config import PickConfig
from binpick.core.frame import Frame

OUTLIER_MADS = 3.0  # a point farther from the plane than this many robust standard deviations is an outlier
MIN_OUTLIER_TOLERANCE_M = 0.0005  # ... or than 0.5 mm, whichever is larger (a perfect plane has MAD 0)
REFIT_ROUNDS = 3
RIDGE_TIE_PX = 0.5  # contact candidates: pixels within this of the largest distance to the outline
MEDIAN_PX = 5  # the surface part is found on the depth median-filtered over this window, pixels
RANSAC_ROUNDS = 200  # planes tried for the surface part
RANSAC_POINTS = 2000  # of the mask's points, at most this many (a fixed-seed sample) vote for a plane
MAX_FACES = 4  # planar faces of a mask the surface is chosen from (a brick shows at most three)


@dataclass(frozen=True)
class PickPose:
    """A suction pick pose. Points in metres, vectors unit length; camera frame, and world
    frame where the frame has a camera pose (else None)."""

    contact_px: tuple[int, int]  # (u, v) pixel of the contact point
    point_m: np.ndarray  # (3,) contact point, camera frame
    normal: np.ndarray  # (3,) surface normal there, pointing towards the camera
    approach: np.ndarray  # (3,) = -normal: the direction the gripper moves onto the surface
    flatness_mm: float  # RMS distance of the disc's inlier points to the fitted plane
    disc_radius_px: float  # radius of the plane-fit disc in pixels
    plane_points: int  # valid-depth pixels of the mask in the disc
    inliers: int  # of those, the points of the final fit
    point_world_m: np.ndarray | None = None
    normal_world: np.ndarray | None = None
    approach_world: np.ndarray | None = None


@dataclass(frozen=True)
class NoPose:
    """Why a mask has no pick pose."""

    reason: str


def pose_settings(cfg: PickConfig) -> dict:
    """The pick settings that decide a pose (a memo key's part): every one but `top_k`, which
    only says how many ranked candidates a single-frame pick returns."""
    return {k: v for k, v in asdict(cfg).items() if k != "top_k"}


def mask_window(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(top, bottom, left, right) pixels, end exclusive, of the box of `mask` (H, W) bool; empty for an empty mask."""
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(mask).view(np.uint8))
    return y, y + h, x, x + w


def outline_distance_px(valid: np.ndarray) -> np.ndarray:
    """(h, w) float32: each pixel's distance in pixels to the nearest pixel off `valid` (h, w) bool,
    the pixels around it counting as off (OpenCV's exact L2 distance transform)."""
    padded = np.pad(valid.astype(np.uint8), 1)
    return cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]


def contact_pixel(valid: np.ndarray, top_left: tuple[int, int]) -> tuple[tuple[int, int], float]:
    """((u, v), distance in pixels) of the pixel of a mask farthest from any pixel off it or
    the image edge; the mask is `valid` (h, w) bool from pixel `top_left` (row, column) on
    (False around it, all its True pixels in it), `valid` must have a True pixel.

    An elongated region has a ridge of such pixels (within RIDGE_TIE_PX of the largest
    distance): of those, the one nearest the ridge's centroid, the first in row-major order on ties.
    """
    distance = outline_distance_px(valid)  # the pixels around it (or the image edge) count as outline
    rows, columns = np.nonzero(distance >= distance.max() - RIDGE_TIE_PX)
    vs, us = rows + top_left[0], columns + top_left[1]
    nearest = int(np.argmin((us - us.mean()) ** 2 + (vs - vs.mean()) ** 2))
    return (int(us[nearest]), int(vs[nearest])), float(distance[rows[nearest], columns[nearest]])


def surface_part(frame: Frame, valid: np.ndarray, top_left: tuple[int, int], tolerance_m: float) -> np.ndarray:
    """(h, w) bool: the largest part of a mask, `valid` (h, w) bool from pixel `top_left` (row,
    column) on, that lies on the dominant plane of its points (module docstring, step 1);
    empty when no pixel is left."""
    rows, columns = np.nonzero(valid)
    vs, us = rows + top_left[0], columns + top_left[1]
    margin = MEDIAN_PX // 2
    top, left = max(vs.min() - margin, 0), max(us.min() - margin, 0)
    window = frame.depth_m[top : vs.max() + margin + 1, left : us.max() + margin + 1]
    smoothed = cv2.medianBlur(np.nan_to_num(window, nan=0.0).astype(np.float32), MEDIAN_PX)  # sensor noise
    points = frame.intrinsics.backproject(us, vs, smoothed[vs - top, us - left])
    rng = np.random.default_rng(0)  # the same part for the same input
    sample = points[rng.choice(len(points), min(len(points), RANSAC_POINTS), replace=False)]
    centroid, normal = fit_plane(sample[dominant_plane_inliers(sample, tolerance_m, rng)])
    on_plane = np.zeros_like(valid)
    on_plane[rows, columns] = np.abs((points - centroid) @ normal) <= tolerance_m
    count, labels, stats, _ = cv2.connectedComponentsWithStats(on_plane.astype(np.uint8), connectivity=4)
    return labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA])) if count > 1 else on_plane


def cup_face(frame: Frame, valid: np.ndarray, top_left: tuple[int, int], cfg: PickConfig) -> np.ndarray:
    """(h, w) bool: the surface of a mask, `valid` (h, w) bool from pixel `top_left` (row, column)
    on, among its planar faces (module docstring, step 1); empty when no pixel is left."""
    tolerance_m, left_over, faces = cfg.surface_tolerance_mm / 1000.0, valid.copy(), []
    while len(faces) < MAX_FACES and left_over.sum() >= cfg.min_plane_points:
        face = surface_part(frame, left_over, top_left, tolerance_m)
        if faces and face.sum() < cfg.min_plane_points:
            break  # the first face is kept whatever its size: the pose says when it is too small
        faces.append(face)
        left_over &= ~face
    window = frame.depth_m[top_left[0] : top_left[0] + valid.shape[0], top_left[1] : top_left[1] + valid.shape[1]]
    fitting = []  # (median depth, face) of the faces the disc fits on
    for face in faces:
        z_m = float(np.median(window[face]))
        if outline_distance_px(face).max() >= cfg.disc_radius_mm / 1000.0 * frame.intrinsics.fx / z_m:
            fitting.append((z_m, face))
    return min(fitting, key=lambda f: f[0])[1] if fitting else faces[0]  # the first of equally near ones


def dominant_plane_inliers(points_m: np.ndarray, tolerance_m: float, rng: np.random.Generator) -> np.ndarray:
    """(N,) bool: the points (N, 3) within `tolerance_m` of the plane, of RANSAC_ROUNDS planes
    through three random points each, that has the most such points (RANSAC)."""
    a, b, c = (points_m[rng.integers(0, len(points_m), RANSAC_ROUNDS)] for _ in range(3))
    normals = np.cross(b - a, c - a)
    lengths = np.linalg.norm(normals, axis=1)
    proper = lengths > 0  # three distinct points that are not in a line
    if not proper.any():
        return np.ones(len(points_m), dtype=bool)
    normals, a = normals[proper] / lengths[proper, None], a[proper]
    near = np.abs(points_m @ normals.T - np.einsum("ij,ij->i", a, normals)) <= tolerance_m  # (N, planes)
    return near[:, int(np.argmax(near.sum(axis=0)))]


def fit_plane(points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centroid (3,), unit normal (3,)) of the least-squares plane through points (N, 3), N >= 3."""
    centroid = points_m.mean(axis=0)
    _, _, vt = np.linalg.svd(points_m - centroid, full_matrices=False)
    return centroid, vt[-1]


def plane_rms_mm(points_m: np.ndarray, centroid: np.ndarray, normal: np.ndarray) -> float:
    """The RMS distance, millimetres, of points (N, 3) metres from the plane through `centroid` (3,)
    with unit `normal` (3,): how flat a surface is under a suction cup."""
    return float(np.sqrt(np.mean(((points_m - centroid) @ normal) ** 2)) * 1000.0)


def within_robust_band(values_m: np.ndarray) -> np.ndarray:
    """(N,) bool: values within max(OUTLIER_MADS * 1.4826 * MAD, MIN_OUTLIER_TOLERANCE_M) of their median."""
    deviation = np.abs(values_m - np.median(values_m))
    return deviation <= max(OUTLIER_MADS * 1.4826 * float(np.median(deviation)), MIN_OUTLIER_TOLERANCE_M)


def robust_plane(points_m: np.ndarray, min_points: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(centroid, normal, inlier mask (N,)) of a plane refitted on its inliers (module
    docstring); None when fewer than `min_points` inliers remain."""
    inliers = within_robust_band(points_m[:, 2])  # the first fit: points of a plausible depth
    if inliers.sum() < min_points:
        return None
    centroid, normal = fit_plane(points_m[inliers])
    for _ in range(REFIT_ROUNDS):
        keep = within_robust_band((points_m - centroid) @ normal)
        if keep.sum() < min_points:
            return None
        if np.array_equal(keep, inliers):
            break
        inliers = keep
        centroid, normal = fit_plane(points_m[inliers])
    return centroid, normal, inliers


def to_world(camera_to_world: np.ndarray, point_m: np.ndarray, vectors: list[np.ndarray]) -> list[np.ndarray]:
    """The point (3,) and direction vectors (3,) mapped by a (4, 4) camera-to-world transform."""
    rotation, translation = camera_to_world[:3, :3], camera_to_world[:3, 3]
    return [rotation @ point_m + translation, *(rotation @ v for v in vectors)]


def pick_pose(frame: Frame, mask: np.ndarray, cfg: PickConfig) -> PickPose | NoPose:
    """The suction pick pose of `mask` (H, W) bool on `frame` (module docstring), or why it has
    none; computed in the mask's box."""
    mask = np.asarray(mask, dtype=bool)
    top, bottom, left, right = mask_window(mask)
    depth = frame.depth_m
    window = depth[top:bottom, left:right]
    valid = mask[top:bottom, left:right] & np.isfinite(window) & (window > 0)
    if valid.sum() < cfg.min_plane_points:
        return NoPose(
            f"too little valid depth: {int(valid.sum())} pixels of {int(np.count_nonzero(mask))} "
            f"(a plane fit needs {cfg.min_plane_points})"
        )
    valid = cup_face(frame, valid, (top, left), cfg)
    if valid.sum() < cfg.min_plane_points:
        return NoPose(
            f"no planar part of {cfg.min_plane_points} pixels: the largest has {int(valid.sum())} "
            f"of the mask's {int(np.count_nonzero(mask))}"
        )
    (u, v), _ = contact_pixel(valid, (top, left))
    k = frame.intrinsics
    radius_px = cfg.disc_radius_mm / 1000.0 * k.fx / float(depth[v, u])
    vs, us = np.nonzero(valid)
    vs, us = vs + top, us + left
    near = (us - u) ** 2 + (vs - v) ** 2 <= radius_px**2
    if near.sum() < cfg.min_plane_points:
        return NoPose(
            f"too few valid-depth pixels within {cfg.disc_radius_mm:g} mm of the contact point: "
            f"{int(near.sum())} (a plane fit needs {cfg.min_plane_points})"
        )
    points = k.backproject(us[near], vs[near], depth[vs[near], us[near]])
    plane = robust_plane(points, cfg.min_plane_points)
    if plane is None:
        return NoPose(f"no plane: fewer than {cfg.min_plane_points} of {int(near.sum())} disc points fit one")
    centroid, normal, inliers = plane
    ray = k.backproject(np.array([u]), np.array([v]), np.array([1.0]))[0]
    if normal @ centroid > 0:
        normal = -normal  # towards the camera, which sits at the origin
    if abs(normal @ ray) < 1e-9:
        return NoPose("the surface is seen edge-on: the contact pixel's ray runs along the fitted plane")
    point = ray * (normal @ centroid) / (normal @ ray)
    flatness_mm = plane_rms_mm(points[inliers], centroid, normal)
    world = to_world(frame.camera_to_world, point, [normal, -normal]) if frame.camera_to_world is not None else None
    return PickPose(
        (u, v),
        point,
        normal,
        -normal,
        flatness_mm,
        float(radius_px),
        int(near.sum()),
        int(inliers.sum()),
        *(world or (None, None, None)),
    )
