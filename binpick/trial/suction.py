"""A physics trial of a suction pick: does the cup lift the object the mask was matched to?

The frame's scene is rebuilt in pybullet (headless, `p.DIRECT`) from its ground truth:
- every ground-truth object at its pose (object -> world), its collision shape a convex
  decomposition of the folder's `mesh.ply` by pybullet's VHACD, its mass the mesh's volume
  times `trial.density_kg_m3`;
- the static surroundings (floor, bin walls, whatever else the camera saw) as one height
  field from the depth map: the ideal depth where the source has it, the objects' pixels
  filled with the farthest surface beside them (the surface under an object is not seen;
  the floor, not the rim, is taken to run on under it), back-projected to the world frame
  and gridded in world x, y (`HEIGHTFIELD_CELL_M`), the lowest point of each cell.
Gravity is -z of the world frame (Siléane's frames and the project's generator have z up).

The scene settles for `trial.settle_steps`; objects that move more than
`trial.settle_tolerance_mm` meanwhile are reported. Then the pick: a ray along the pose's
approach vector, from `trial.approach_distance_mm` before the contact point to as far past
it, finds the body the cup touches. No object there: `no_contact`. The seal holds where
the surface normal at the hit is within `trial.seal_angle_deg` of the approach (opposite
to it) and the surface under the cup is flat: rays along the approach through the cup's disc
(`trial.cup_radius_mm`; `SEAL_RAYS`) all meet the scene, and their hits lie within
`trial.seal_flatness_mm` (RMS) of the plane fitted to them (`surface_flatness_mm`); else
`no_seal`. The surface is the simulated one, not the frame's depth, so the sensor's noise
does not decide the seal. The
cup then holds the body at the hit point with a finite force, `trial.holding_force_weights`
times the body's weight, and rises `trial.lift_height_mm` over `trial.lift_steps`, then
holds `trial.hold_steps`. The body is lifted when it rose at least the lift height less
`trial.lifted_tolerance_mm`, else `force_exceeded` (pinned, or too heavy with what it
drags). Disturbance: the largest displacement of any other object during the pick,
millimetres; a lift that moved another object more than `trial.max_disturbance_mm` is
`dragged_others`. Otherwise a lifted body other than the matched object is
`wrong_object`, the matched one `success`.
Everything is deterministic for a given input (no randomness; pybullet is deterministic).
"""

from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as p

from binpick.core.config import SynthConfig, TrialConfig
from binpick.core.depth import inpaint_missing_depth
from binpick.core.frame import Frame
from binpick.data.mesh import Pose, TriangleMesh, matrix_to_quaternion_xyzw
from binpick.picking.pose import fit_plane, plane_rms_mm
from binpick.synth.generator import FRICTION, GRAVITY_M_S2, TIME_STEP_S, brick_collision_shape, build_bin

SEAL_RAYS = 8  # rays on each of the cup disc's two rings (`surface_flatness_mm`), besides the centre's
HEIGHTFIELD_CELL_M = 0.004  # cell size of the static surroundings' height field, metres
RING_PX = 5  # width of the ring around a hole whose farthest surface fills it, pixels
FLOOR_BAND_M = 0.01  # ... the ring's pixels within this of its farthest value are that surface
SNAPSHOT_WIDTH_PX, SNAPSHOT_HEIGHT_PX = 320, 240  # the lift snapshots (`snapshot`)
SNAPSHOT_EYE_OFFSET_M = np.array([0.0, -0.32, 0.42])  # their eye, from the contact point: in front of it and above
SNAPSHOT_FOV_DEG = 40.0  # vertical field of view
SNAPSHOT_OBJECT_RGBA = [0.85, 0.6, 0.35, 1.0]  # the objects in the snapshots ...
SNAPSHOT_MATCHED_RGBA = [0.3, 0.8, 0.35, 1.0]  # ... the one the mask matched ...
SNAPSHOT_WRONG_RGBA = [0.9, 0.2, 0.2, 1.0]  # ... and another one the cup held


@dataclass(frozen=True)
class Heightfield:
    """The static surroundings as world heights on a regular world-xy grid of HEIGHTFIELD_CELL_M
    cells: solid below, so nothing falls through it."""

    origin_xy_m: np.ndarray  # (2,) world x, y of cell (0, 0)'s corner
    heights_m: np.ndarray  # (X, Y) world z of the surface in each cell


@dataclass(frozen=True)
class TrialScene:
    """What a trial rebuilds: the objects (segmentation id -> object-to-world pose), their one
    mesh (object frame, metres) and the static surroundings."""

    mesh: TriangleMesh
    objects: dict[int, Pose]
    surroundings: "Heightfield | SynthConfig"  # the generator's bin (its config) or a height field


@dataclass(frozen=True)
class TrialResult:
    """The outcome of one pick trial (module docstring)."""

    outcome: str  # one of binpick.trial.OUTCOMES
    attached_id: int | None  # segmentation id of the body the cup held, None without a seal
    seal_angle_deg: float  # angle between the approach and the touched surface's normal (NaN: no contact)
    lift_mm: float  # how far the held point of the body rose (NaN when nothing was held)
    disturbance_mm: float  # largest displacement of any other object during the pick
    settle_moved: tuple[int, ...]  # objects that moved more than the settle tolerance while settling
    settle_max_mm: float  # the largest settling displacement


def fill_under_objects(values: np.ndarray, holes: np.ndarray) -> np.ndarray:
    """`values` (H, W) float (depth, metres) with the `holes` (H, W) bool filled from the farthest
    surface around each: per connected hole, the pixels of a ring `RING_PX` wide around it that
    lie within `FLOOR_BAND_M` of the ring's largest value are the sources (the floor, not the
    bin's rim or a wall), and Navier-Stokes inpainting (OpenCV, float) fills the hole from them.
    Holes with no finite value around them stay NaN."""
    values = np.asarray(values, dtype=np.float32)
    count, labels = cv2.connectedComponents(holes.astype(np.uint8), connectivity=8)
    kernel = np.ones((2 * RING_PX + 1, 2 * RING_PX + 1), np.uint8)
    unknown, lonely = holes | ~np.isfinite(values), np.zeros_like(holes)
    for label in range(1, count):
        region = (labels == label).astype(np.uint8)
        ring = cv2.dilate(region, kernel).astype(bool) & ~unknown
        if not ring.any():
            lonely |= region.astype(bool)
            continue
        unknown |= ring & (values < values[ring].max() - FLOOR_BAND_M)  # nearer surfaces are no source
    filled = cv2.inpaint(
        np.where(unknown, 0.0, values).astype(np.float32), unknown.astype(np.uint8), RING_PX, cv2.INPAINT_NS
    )
    return np.where(holes, np.where(lonely, np.nan, filled), values).astype(np.float32)


def static_surroundings(frame: Frame, object_pixels: np.ndarray) -> Heightfield:
    """The non-object surface the frame saw, as a world-frame height map (module docstring);
    the frame needs `camera_to_world`."""
    depth = np.array(frame.depth_gt_m if frame.depth_gt_m is not None else frame.depth_m, dtype=np.float32)
    depth = inpaint_missing_depth(np.where(object_pixels, 0.0, depth))  # sensor holes only ...
    depth = fill_under_objects(depth, object_pixels)  # ... then under the objects
    v, u = np.nonzero(np.isfinite(depth))
    points = frame.intrinsics.backproject(u, v, depth[v, u])
    world = points @ frame.camera_to_world[:3, :3].T + frame.camera_to_world[:3, 3]
    origin = world[:, :2].min(axis=0)
    cells = np.floor((world[:, :2] - origin) / HEIGHTFIELD_CELL_M).astype(np.int64)
    shape = tuple(cells.max(axis=0) + 1)
    heights = np.full(shape, np.inf)
    # The lowest point of each cell: a cell holding floor and wall (or rim) points is floor, so
    # the walls' steep sides stand at most a cell outside where they are, never inside the bin.
    np.minimum.at(heights, (cells[:, 0], cells[:, 1]), world[:, 2])
    empty = ~np.isfinite(heights)  # cells no pixel saw (behind the bin's rim, under overhangs): the lowest beside
    lowest = -fill_under_objects(np.where(empty, np.nan, -heights), empty)
    return Heightfield(origin, lowest.astype(np.float64))


def mesh_volume_m3(mesh: TriangleMesh) -> float:
    """Volume of a closed triangle mesh (divergence theorem), cubic metres."""
    a, b, c = (mesh.vertices[mesh.faces[:, i]] for i in range(3))
    return float(abs(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0)


def _add_heightfield(client: int, field: Heightfield) -> int:
    nx, ny = field.heights_m.shape
    # pybullet's height field: x fastest in the data, centred on the body's origin in x, y and
    # halfway between its lowest and highest height in z.
    shape = p.createCollisionShape(
        p.GEOM_HEIGHTFIELD,
        meshScale=[HEIGHTFIELD_CELL_M, HEIGHTFIELD_CELL_M, 1.0],
        heightfieldData=field.heights_m.T.ravel().tolist(),
        numHeightfieldRows=nx,
        numHeightfieldColumns=ny,
        physicsClientId=client,
    )
    centre = [
        *(field.origin_xy_m + np.array([nx, ny]) * HEIGHTFIELD_CELL_M / 2),
        (field.heights_m.min() + field.heights_m.max()) / 2,
    ]
    return p.createMultiBody(0.0, shape, -1, centre, physicsClientId=client)


def build_world(client: int, scene: TrialScene, cfg: TrialConfig) -> dict[int, int]:
    """The scene in a pybullet client; returns {body id: segmentation id} of the objects.

    The project's synthetic scenes (`surroundings` a SynthConfig) get the generator's own bin
    and brick collision boxes, the geometry their poses were settled in; other data the
    height field and the mesh's convex hull (pybullet's, of the mesh vertices), drawn as the
    mesh (what `snapshot` shows).
    """
    p.setGravity(0, 0, -GRAVITY_M_S2, physicsClientId=client)
    p.setTimeStep(TIME_STEP_S, physicsClientId=client)
    if isinstance(scene.surroundings, Heightfield):
        static = [_add_heightfield(client, scene.surroundings)]
        shape = p.createCollisionShape(p.GEOM_MESH, vertices=scene.mesh.vertices.tolist(), physicsClientId=client)
        visual = p.createVisualShape(
            p.GEOM_MESH,
            vertices=scene.mesh.vertices.tolist(),
            indices=scene.mesh.faces.ravel().tolist(),
            physicsClientId=client,
        )
    else:
        before = p.getNumBodies(physicsClientId=client)
        build_bin(client, scene.surroundings, np.random.default_rng(0), 0.0)  # colours are not simulated
        static = list(range(before, p.getNumBodies(physicsClientId=client)))
        shape, visual = brick_collision_shape(client, scene.surroundings), -1  # boxes render as they are
    mass = mesh_volume_m3(scene.mesh) * cfg.density_kg_m3
    bodies = {}
    for segmentation_id, pose in sorted(scene.objects.items()):
        body = p.createMultiBody(
            mass, shape, visual, pose.t.tolist(), matrix_to_quaternion_xyzw(pose.R), physicsClientId=client
        )
        bodies[body] = segmentation_id
    for body in [*static, *bodies]:
        p.changeDynamics(body, -1, lateralFriction=FRICTION, physicsClientId=client)
    return bodies


def body_positions(client: int, bodies: dict[int, int]) -> dict[int, np.ndarray]:
    """World position (3,) of each body of `bodies` (body id -> segmentation id), metres."""
    return {b: np.array(p.getBasePositionAndOrientation(b, physicsClientId=client)[0]) for b in bodies}


def _moved_mm(before: dict[int, np.ndarray], after: dict[int, np.ndarray]) -> dict[int, float]:
    return {b: float(np.linalg.norm(after[b] - before[b]) * 1000.0) for b in before}


def _lift(client: int, body: int, hit_m: np.ndarray, cfg: TrialConfig) -> float:
    """Hold `body` at the world point `hit_m` with the cup's finite force and raise the cup;
    returns how far the held point of the body rose, millimetres (the cup holds a point: the
    body may swing about it)."""
    position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=client)
    local = p.multiplyTransforms(*p.invertTransform(position, orientation), hit_m.tolist(), [0, 0, 0, 1])[0]
    weight = p.getDynamicsInfo(body, -1, physicsClientId=client)[0] * GRAVITY_M_S2
    cup = p.createConstraint(
        body, -1, -1, -1, p.JOINT_POINT2POINT, [0, 0, 0], local, hit_m.tolist(), physicsClientId=client
    )
    for step in range(1, cfg.lift_steps + cfg.hold_steps + 1):
        rise = min(step, cfg.lift_steps) / cfg.lift_steps * cfg.lift_height_mm / 1000.0
        p.changeConstraint(
            cup, (hit_m + [0, 0, rise]).tolist(), maxForce=cfg.holding_force_weights * weight, physicsClientId=client
        )
        p.stepSimulation(physicsClientId=client)
    held = p.multiplyTransforms(*p.getBasePositionAndOrientation(body, physicsClientId=client), local, [0, 0, 0, 1])[0]
    return float((held[2] - hit_m[2]) * 1000.0)


@dataclass(frozen=True)
class SuctionPick:
    """A pick to try: the contact point (3,) and unit approach (3,) in the world frame, and the
    segmentation id of the object its mask matched (-1: none)."""

    point_m: np.ndarray
    approach: np.ndarray
    matched_id: int


def surface_flatness_mm(client: int, pick: SuctionPick, cfg: TrialConfig) -> float:
    """The RMS distance, millimetres, of the scene's surface under the cup from its plane: the hits
    of rays along the approach through the centre and SEAL_RAYS points on each of two rings of
    the cup's disc (half and the whole `cfg.cup_radius_mm`), from `cfg.approach_distance_mm`
    before the disc to as far past it, with the plane fitted to them; infinite when a ray meets
    nothing (the cup hangs over an edge into the void)."""
    reach = cfg.approach_distance_mm / 1000.0
    across = np.cross(pick.approach, [1.0, 0.0, 0.0] if abs(pick.approach[0]) < 0.9 else [0.0, 1.0, 0.0])
    across /= np.linalg.norm(across)
    angles = np.linspace(0.0, 2 * np.pi, SEAL_RAYS, endpoint=False)
    ring = np.outer(np.cos(angles), across) + np.outer(np.sin(angles), np.cross(pick.approach, across))
    radius = cfg.cup_radius_mm / 1000.0
    disc = pick.point_m + np.vstack([np.zeros(3), ring * radius / 2, ring * radius])
    hits = p.rayTestBatch(
        (disc - reach * pick.approach).tolist(), (disc + reach * pick.approach).tolist(), physicsClientId=client
    )
    if any(hit[0] < 0 for hit in hits):
        return float("inf")
    points = np.array([hit[3] for hit in hits])
    return plane_rms_mm(points, *fit_plane(points))


def try_pick(
    client: int, bodies: dict[int, int], settled: dict[int, np.ndarray], pick: SuctionPick, cfg: TrialConfig
) -> tuple[str, int | None, float, float, float]:
    """(outcome, attached segmentation id, seal angle degrees, lift mm, disturbance mm) of one
    pick from the `settled` positions of `bodies` (body id -> segmentation id); a body the cup
    held stays held (`release` lets go)."""
    reach = cfg.approach_distance_mm / 1000.0
    hit = p.rayTest(
        (pick.point_m - reach * pick.approach).tolist(),
        (pick.point_m + reach * pick.approach).tolist(),
        physicsClientId=client,
    )[0]
    body, normal = hit[0], np.array(hit[4])
    if body not in bodies:
        return "no_contact", None, float("nan"), float("nan"), 0.0
    angle = float(np.degrees(np.arccos(np.clip(-normal @ pick.approach, -1.0, 1.0))))
    if angle > cfg.seal_angle_deg or surface_flatness_mm(client, pick, cfg) > cfg.seal_flatness_mm:
        return "no_seal", None, angle, float("nan"), 0.0
    lift = _lift(client, body, np.array(hit[3]), cfg)
    after = _moved_mm(settled, body_positions(client, bodies))
    disturbance = max((mm for b, mm in after.items() if b != body), default=0.0)
    if lift < cfg.lift_height_mm - cfg.lifted_tolerance_mm:
        return "force_exceeded", bodies[body], angle, lift, disturbance
    if disturbance > cfg.max_disturbance_mm:
        return "dragged_others", bodies[body], angle, lift, disturbance
    return ("success" if bodies[body] == pick.matched_id else "wrong_object"), bodies[body], angle, lift, disturbance


def release(client: int) -> None:
    """The cup lets go of whatever it holds (every constraint of the client)."""
    for uid in [
        p.getConstraintUniqueId(i, physicsClientId=client) for i in range(p.getNumConstraints(physicsClientId=client))
    ]:
        p.removeConstraint(uid, physicsClientId=client)


@dataclass(frozen=True)
class LiftSnapshots:
    """A pick trial seen from the side (`snapshot`): before the cup comes and with the cup at the
    top of its lift. The object the mask matched is green, the body the cup held (another) red."""

    outcome: str
    before: np.ndarray  # (SNAPSHOT_HEIGHT_PX, SNAPSHOT_WIDTH_PX, 3) uint8 RGB
    after: np.ndarray


def snapshot(client: int, target_m: np.ndarray) -> np.ndarray:
    """RGB (SNAPSHOT_HEIGHT_PX, SNAPSHOT_WIDTH_PX, 3) uint8 of the client's bodies seen from
    SNAPSHOT_EYE_OFFSET_M beside the world point `target_m` (pybullet's tiny renderer)."""
    view = p.computeViewMatrix((target_m + SNAPSHOT_EYE_OFFSET_M).tolist(), target_m.tolist(), [0, 0, 1])
    projection = p.computeProjectionMatrixFOV(SNAPSHOT_FOV_DEG, SNAPSHOT_WIDTH_PX / SNAPSHOT_HEIGHT_PX, 0.05, 5.0)
    rgba = p.getCameraImage(
        SNAPSHOT_WIDTH_PX, SNAPSHOT_HEIGHT_PX, view, projection, renderer=p.ER_TINY_RENDERER, physicsClientId=client
    )[2]
    return np.reshape(np.asarray(rgba, dtype=np.uint8), (SNAPSHOT_HEIGHT_PX, SNAPSHOT_WIDTH_PX, 4))[:, :, :3]


def settled_world(
    client: int, scene: TrialScene, cfg: TrialConfig
) -> tuple[dict[int, int], dict[int, np.ndarray], dict[int, np.ndarray]]:
    """The scene built in `client` and settled for `cfg.settle_steps`: ({body id: segmentation
    id}, positions before settling, positions after)."""
    bodies = build_world(client, scene, cfg)
    initial = body_positions(client, bodies)
    for _ in range(cfg.settle_steps):
        p.stepSimulation(physicsClientId=client)
    return bodies, initial, body_positions(client, bodies)


def lift_snapshots(scene: TrialScene, pick: SuctionPick, cfg: TrialConfig) -> LiftSnapshots:
    """One pick trial (as `run_trial` tries it) with a snapshot before the approach and one at
    the top of the lift, both looking at the contact point."""
    client = p.connect(p.DIRECT)
    try:
        bodies, _, settled = settled_world(client, scene, cfg)
        for body, segmentation_id in bodies.items():
            colour = SNAPSHOT_MATCHED_RGBA if segmentation_id == pick.matched_id else SNAPSHOT_OBJECT_RGBA
            p.changeVisualShape(body, -1, rgbaColor=colour, physicsClientId=client)
        before = snapshot(client, pick.point_m)
        outcome, attached, *_ = try_pick(client, bodies, settled, pick, cfg)
        held = next((b for b, segmentation_id in bodies.items() if segmentation_id == attached), None)
        if held is not None and attached != pick.matched_id:
            p.changeVisualShape(held, -1, rgbaColor=SNAPSHOT_WRONG_RGBA, physicsClientId=client)
        return LiftSnapshots(outcome, before, snapshot(client, pick.point_m))
    finally:
        p.disconnect(client)


def run_trial(scene: TrialScene, pick: SuctionPick, cfg: TrialConfig) -> TrialResult:
    """One pick trial (module docstring) in a client of its own: the scene built, settled and the
    pick tried, so that the result depends on the scene, the pick and the settings alone (a
    second pick tried in the same client after restoring the settled state would inherit the
    solver's contact cache from the first)."""
    client = p.connect(p.DIRECT)
    try:
        bodies, initial, settled = settled_world(client, scene, cfg)
        settle = _moved_mm(initial, settled)
        moved = tuple(sorted(bodies[b] for b, mm in settle.items() if mm > cfg.settle_tolerance_mm))
        return TrialResult(*try_pick(client, bodies, settled, pick, cfg), moved, max(settle.values(), default=0.0))
    finally:
        p.disconnect(client)


def trial_scene(
    frame: Frame, objects: dict[int, Pose], mesh: TriangleMesh, generator: SynthConfig | None = None
) -> TrialScene:
    """The trial scene of a frame with ground-truth object poses (segmentation id -> object to
    world) and their mesh: in the generator's own bin when the frame is one of the project's
    synthetic scenes (`generator`, the config that made it), else in the surroundings its
    depth shows (the frame needs `camera_to_world`)."""
    if generator is not None:
        return TrialScene(mesh, dict(objects), generator)
    if frame.camera_to_world is None:
        raise ValueError(f"frame {frame.frame_id}: no camera pose, so the surroundings cannot be placed in the world")
    object_pixels = np.zeros(frame.shape, dtype=bool)
    for instance in frame.instances or ():
        object_pixels |= instance.mask
    return TrialScene(mesh, dict(objects), static_surroundings(frame, object_pixels))
