"""How good the pick poses of the chosen masks are, against ground truth.

For each frame and choice (the best mask of a weight configuration, and the topmost mask):
the pick pose of the chosen mask (`binpick.picking.pose`) and, where the data allows,
- `on_object`: whether the contact pixel lies on the ground-truth object the mask was
  matched to (its visible segmentation at that pixel); undefined without ground truth or
  a match;
- `surface_distance_mm`: the 3-D distance from the contact point to the surface of that
  object's mesh (`mesh.ply` of a Siléane folder) posed in the camera frame
  (`inverse(camera_to_world) @ object_to_world`);
- `normal_error_deg`: the angle between the estimated normal and the mesh's outward face
  normal at the closest point.
Both are undefined (NaN) where the data has no mesh, poses or camera pose (captures).
"""

import math
from collections.abc import Callable
from functools import cache, partial
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from binpick.core.code import code_and_libraries_sha256
from binpick.core.config import PickConfig
from binpick.core.errors import DatasetError
from binpick.core.frame import Frame
from binpick.core.memo import Memo, canonical
from binpick.data.bop import BopDataset
from binpick.data.capture import CaptureDataset
from binpick.data.mesh import Pose, TriangleMesh, read_ply, surface_error
from binpick.data.sileane import MESH_FILE, SileaneDataset
from binpick.picking.pose import NoPose, PickPose, pick_pose
from binpick.proposals.records import MaskRecord, decode_mask
from binpick.scoring.scorer import CHOICES

POSE_COLUMNS = [
    "frame_id",
    "choice",
    "mask_id",
    "gt_instance_id",
    "contact_u",
    "contact_v",
    "point_x_m",
    "point_y_m",
    "point_z_m",
    "normal_x",
    "normal_y",
    "normal_z",
    "flatness_mm",
    "no_pose_reason",
    "on_object",
    "surface_distance_mm",
    "normal_error_deg",
]
POSE_CODE = "binpick/picking/evaluation.py"  # the module whose import closure decides a pose row


def read_pick_poses(path: Path) -> pd.DataFrame | None:
    """The trial stage's `pick_poses.csv` of a configuration (columns POSE_COLUMNS), None when missing."""
    try:
        return pd.read_csv(path, dtype={"frame_id": str, "no_pose_reason": object})
    except (FileNotFoundError, pd.errors.EmptyDataError):
        return None


def pose_errors(
    frame: Frame, pose: PickPose, gt_instance_id: int, object_to_world: Pose | None, mesh: TriangleMesh | None
) -> dict[str, float]:
    """`on_object` (1.0 / 0.0), `surface_distance_mm`, `normal_error_deg` of a pose against the
    matched instance `gt_instance_id` (-1: none); NaN where undefined (module docstring)."""
    errors = {"on_object": math.nan, "surface_distance_mm": math.nan, "normal_error_deg": math.nan}
    instance = next((i for i in frame.instances or () if i.instance_id == gt_instance_id), None)
    if instance is None:
        return errors
    u, v = pose.contact_px
    errors["on_object"] = float(instance.mask[v, u])
    if object_to_world is not None and mesh is not None and frame.camera_to_world is not None:
        world_to_camera = Pose(frame.camera_to_world[:3, :3], frame.camera_to_world[:3, 3]).inverse()
        distance_m, angle = surface_error(mesh, world_to_camera @ object_to_world, pose.point_m, pose.normal)
        errors["surface_distance_mm"], errors["normal_error_deg"] = distance_m * 1000.0, angle
    return errors


def pose_row(
    frame: Frame,
    mask_id: int,
    gt_instance_id: int,
    result: PickPose | NoPose,
    object_to_world: Pose | None,
    mesh: TriangleMesh | None,
) -> dict:
    """A mask's row of `pick_poses.csv` without its choice (POSE_COLUMNS but `choice`)."""
    row = {"frame_id": frame.frame_id, "mask_id": mask_id, "gt_instance_id": gt_instance_id}
    if isinstance(result, NoPose):
        return {**row, "no_pose_reason": result.reason}
    (u, v), p, n = result.contact_px, result.point_m, result.normal
    return {
        **row,
        "contact_u": u,
        "contact_v": v,
        "point_x_m": p[0],
        "point_y_m": p[1],
        "point_z_m": p[2],
        "normal_x": n[0],
        "normal_y": n[1],
        "normal_z": n[2],
        "flatness_mm": result.flatness_mm,
        **pose_errors(frame, result, gt_instance_id, object_to_world, mesh),
    }


def pose_key(
    frame: Frame | dict,
    proposer_hash: str,
    mask_id: int,
    gt_instance_id: int,
    object_to_world: Pose | None,
    mesh: TriangleMesh | dict | None,
    cfg: PickConfig,
    code: str,
) -> dict:
    """What decides a chosen mask's pose row (the memo's key): the frame, the proposer's SHA-256
    and the mask's index among its records, the matched instance and its object-to-world pose,
    the mesh, the pick settings and `code` (`code_and_libraries_sha256(POSE_CODE)`). The frame
    and the mesh may be given in their canonical form (`binpick.core.memo.canonical`), made once
    for all of a frame's masks."""
    return {
        "frame": frame,
        "proposer": proposer_hash,
        "mask_id": mask_id,
        "gt_instance_id": gt_instance_id,
        "object_to_world": object_to_world,
        "mesh": mesh,
        "pick": cfg,
        "code": code,
    }


def posed_mask_row(
    frame: Frame,
    records: Callable[[], list[MaskRecord]],
    mask_id: int,
    gt_instance_id: int,
    object_to_world: Pose | None,
    mesh: TriangleMesh | None,
    cfg: PickConfig,
) -> dict:
    """`pose_row` of the pick pose of mask `mask_id` of `records()` on `frame`."""
    result = pick_pose(frame, decode_mask(records()[mask_id]), cfg)
    return pose_row(frame, mask_id, gt_instance_id, result, object_to_world, mesh)


def chosen_pick_poses(
    chosen: dict[str, pd.DataFrame],
    matched: pd.Series,
    load_frame: Callable[[str], Frame],
    load_records: Callable[[Frame], list[MaskRecord]],
    proposer_hash: str,
    object_poses: Callable[[str], dict[int, Pose]],
    mesh: TriangleMesh | None,
    cfg: PickConfig,
    memo: Memo,
) -> dict[str, pd.DataFrame]:
    """Per weight configuration, one row per frame and choice with a chosen mask (columns
    POSE_COLUMNS, frames in its table's order, best before topmost).

    `chosen[name]` holds a score stage's chosen masks (`frame_id`, `<choice>_mask_id`); `matched`
    maps (frame_id, mask_id) to the matched ground-truth instance (-1: none), as the features
    table has it; `load_records(frame)` gives the frame's records as the proposer of SHA-256
    `proposer_hash` made them (its cache); `object_poses(frame_id)` gives segmentation id ->
    object-to-world pose (empty without ground-truth poses). Each frame is loaded once and each
    of its masks posed once, whichever configurations and choices chose it; a mask's pose row is
    kept in `memo` under the frame, the proposer, the mask, its match, the mesh, the pick settings
    and POSE_CODE (`pose_key`), so a mask any run posed before is not posed again, and a frame's
    records are read only for a mask not posed before.
    """
    masks = {
        name: {
            str(row["frame_id"]): {c: int(row[f"{c}_mask_id"]) for c in CHOICES if pd.notna(row[f"{c}_mask_id"])}
            for _, row in table.iterrows()
        }
        for name, table in chosen.items()
    }
    frame_ids = list(dict.fromkeys(frame_id for by_frame in masks.values() for frame_id in by_frame))
    rows: dict[str, dict[str, list[dict]]] = {name: {} for name in chosen}
    code, mesh_key = code_and_libraries_sha256(POSE_CODE), canonical(mesh)
    for frame_id in tqdm(frame_ids, desc="pick poses", unit="frame"):
        if not any(by_frame.get(frame_id) for by_frame in masks.values()):
            continue
        frame = load_frame(frame_id)
        frame_key, poses, posed = canonical(frame), object_poses(frame.frame_id), {}
        records = cache(partial(load_records, frame))
        for name, by_frame in masks.items():
            for choice, mask_id in by_frame.get(frame_id, {}).items():
                if mask_id not in posed:
                    gt = int(matched.get((frame.frame_id, mask_id), -1))
                    key = pose_key(frame_key, proposer_hash, mask_id, gt, poses.get(gt), mesh_key, cfg, code)
                    compute = partial(posed_mask_row, frame, records, mask_id, gt, poses.get(gt), mesh, cfg)
                    posed[mask_id] = memo.get("pick_pose", key, compute)
                rows[name].setdefault(frame_id, []).append({**posed[mask_id], "choice": choice})
    return {
        name: pd.DataFrame([row for frame_id in by_frame for row in rows[name].get(frame_id, [])]).reindex(
            columns=POSE_COLUMNS
        )
        for name, by_frame in masks.items()
    }


def ground_truth_geometry(
    dataset: SileaneDataset | CaptureDataset | BopDataset,
) -> tuple[Callable[[str], dict[int, Pose]], TriangleMesh | None]:
    """(frame id -> {instance id: object-to-world pose}, the object mesh) of a dataset: a
    Siléane folder's gt json poses and `mesh.ply`; a BOP split's scene_gt poses (where the
    scene gives the camera pose) and its one model, when `models/` holds exactly one (the
    trial stages simulate one object kind); nothing for a capture folder."""
    if isinstance(dataset, BopDataset):
        models = sorted(dataset.models.glob("obj_*.ply"))
        if len(models) != 1:
            return (lambda frame_id: {}), None
        obj_id = int(models[0].stem.split("_")[1])

        def poses(frame_id: str) -> dict[int, Pose]:
            objects = dataset.ground_truth(frame_id)
            other = sorted({o.obj_id for o in objects} - {obj_id})
            if other:
                raise DatasetError(
                    dataset.models,
                    f"frame {frame_id}: its ground truth names obj_id {other} without a model here "
                    f"(only {models[0].name}): the trial stages need each object's mesh",
                )
            return {o.instance_id: o.object_to_world for o in objects if o.object_to_world is not None}

        return poses, dataset.mesh(obj_id)
    if not isinstance(dataset, SileaneDataset):
        return (lambda frame_id: {}), None
    mesh_path = dataset.root / MESH_FILE
    return (
        (lambda frame_id: {o.segmentation_id: o.pose for o in dataset.ground_truth(frame_id)}),
        read_ply(mesh_path) if mesh_path.is_file() else None,
    )


def pick_summary(poses: pd.DataFrame) -> dict:
    """Per choice: frames with a pose and without, the rate of contacts on the matched object,
    and the median surface distance (mm) and normal error (degrees); None where undefined."""
    summary = {}
    for choice in CHOICES:
        rows = poses[poses["choice"] == choice]
        posed = rows[rows["no_pose_reason"].isna()]

        def stat(column: str, reduce: Callable, posed: pd.DataFrame = posed) -> float | None:
            values = posed[column].dropna().to_numpy(dtype=np.float64)
            return float(reduce(values)) if values.size else None

        summary[choice] = {
            "frames_with_pose": len(posed),
            "frames_no_pose": len(rows) - len(posed),
            "contact_on_object_rate": stat("on_object", np.mean),
            "median_surface_distance_mm": stat("surface_distance_mm", np.median),
            "median_normal_error_deg": stat("normal_error_deg", np.median),
        }
    return summary
