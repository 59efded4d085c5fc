"""Pick trials of the chosen masks' poses, of the oracle's, and their summary.

For each frame: the trial scene (`binpick.trial.suction`), then one trial per chosen mask
with a pick pose (the trial stage's `pick_poses.csv`: best and topmost mask), each from the
freshly settled scene. A chosen mask without a pose is the outcome `no_pose`.

Physics is computed once: a trial's result and a pick's lift snapshots are kept in the
store of results computed once (`binpick.core.memo`) under what decides them (the scene:
its objects' poses, mesh and surroundings; the pick; the trial settings; the code of
`binpick/trial/suction.py` and what it imports), so that a pick another configuration, an
earlier run or another experiment already tried on the same scene is not simulated again.

The oracle, the ceiling of any mask choice: per frame the most visible ground-truth object
(largest visible fraction; among equals the topmost, lowest median depth), picked at its
own pick pose (`binpick.picking.pose` on its ground-truth mask).
"""

from collections.abc import Callable
from dataclasses import asdict
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from binpick.core.code import code_and_libraries_sha256
from binpick.core.config import DatasetConfig, PickConfig, SynthConfig, TrialConfig
from binpick.core.frame import Frame
from binpick.core.memo import Memo, canonical
from binpick.data.mesh import Pose, TriangleMesh
from binpick.picking.pose import PickPose, pick_pose, to_world
from binpick.synth.generator import BOP_SPLIT
from binpick.trial import ATTACHED, NO_POSE, ORACLE, OUTCOMES
from binpick.trial.suction import LiftSnapshots, SuctionPick, TrialScene, lift_snapshots, run_trial, trial_scene

TRIAL_COLUMNS = [
    "frame_id",
    "choice",
    "matched_id",
    "outcome",
    "attached_id",
    "seal_angle_deg",
    "lift_mm",
    "disturbance_mm",
    "settle_moved",
    "settle_max_mm",
]
TRIAL_CODE = "binpick/trial/suction.py"  # the module whose import closure decides a trial's result


def generator_scenes(dataset: DatasetConfig, synth: SynthConfig) -> SynthConfig | None:
    """`synth` when the dataset is the generator's own output (its Siléane folder, or the split of
    the BOP dataset it writes with `synth.format=bop`), whose scenes the trial rebuilds in the
    generator's bin; else None (the surroundings come from the depth map)."""
    written = Path(synth.out_dir) / BOP_SPLIT if synth.format == "bop" else Path(synth.out_dir)
    return synth if dataset.format == synth.format and Path(dataset.root) == written else None


def world_pick(camera_to_world: np.ndarray, point_m: np.ndarray, normal: np.ndarray, matched_id: int) -> SuctionPick:
    """A camera-frame pick pose (point, normal towards the camera) as a world-frame SuctionPick
    (`camera_to_world` (4, 4): the frame's camera pose)."""
    point_world, approach_world = to_world(camera_to_world, point_m, [-normal])
    return SuctionPick(point_world, approach_world, matched_id)


def trial_settings(cfg: TrialConfig) -> dict:
    """The trial settings that decide a trial's physics: every one but `figure_frames`, which only
    says which frames the figure shows."""
    return {k: v for k, v in asdict(cfg).items() if k != "figure_frames"}


def trial_key(scene: TrialScene | dict, pick: SuctionPick, cfg: TrialConfig, code: str) -> dict:
    """What decides a trial's result and its lift snapshots (the memo's key, module docstring):
    the scene (or its canonical form, `binpick.core.memo.canonical`, made once for all of a
    frame's picks), the pick, `trial_settings` and `code`, the SHA-256 of the trial's code
    (`code_and_libraries_sha256(TRIAL_CODE)`)."""
    return {"scene": scene, "pick": pick, "trial": trial_settings(cfg), "code": code}


def frame_trials(
    frame: Frame,
    picks: list[tuple[str, int, SuctionPick | None]],
    scene: TrialScene,
    cfg: TrialConfig,
    memo: Memo,
    code: str,
) -> list[dict]:
    """Rows (TRIAL_COLUMNS) of a frame's picks, given as (choice, matched id, pick or None: no
    pose), tried on the frame's trial `scene` (`trial_key`'s `code`)."""
    scene_key = canonical(scene)
    by_choice = {
        choice: memo.get("trial", trial_key(scene_key, pick, cfg, code), partial(run_trial, scene, pick, cfg))
        for choice, _, pick in picks
        if pick is not None
    }
    rows = []
    for choice, matched, _ in picks:
        row = {"frame_id": frame.frame_id, "choice": choice, "matched_id": matched}
        result = by_choice.get(choice)
        if result is None:
            rows.append({**row, "outcome": NO_POSE})
            continue
        rows.append(
            {
                **row,
                "outcome": result.outcome,
                "attached_id": result.attached_id,
                "seal_angle_deg": result.seal_angle_deg,
                "lift_mm": result.lift_mm,
                "disturbance_mm": result.disturbance_mm,
                "settle_moved": " ".join(map(str, result.settle_moved)),
                "settle_max_mm": result.settle_max_mm,
            }
        )
    return rows


def pose_picks(frame: Frame, rows: pd.DataFrame) -> list[tuple[str, int, SuctionPick | None]]:
    """The picks of a frame's rows of `pick_poses.csv` (binpick/picking/evaluation.py)."""
    points = rows[["point_x_m", "point_y_m", "point_z_m"]].to_numpy(np.float64)
    normals = rows[["normal_x", "normal_y", "normal_z"]].to_numpy(np.float64)
    picks = []
    for i, (choice, matched, reason) in enumerate(zip(rows["choice"], rows["gt_instance_id"], rows["no_pose_reason"])):
        pick = None if pd.notna(reason) else world_pick(frame.camera_to_world, points[i], normals[i], int(matched))
        picks.append((choice, int(matched), pick))
    return picks


def chosen_mask_trials(
    poses: dict[str, pd.DataFrame],
    load_frame: Callable[[str], Frame],
    object_poses: Callable[[str], dict[int, Pose]],
    mesh: TriangleMesh,
    generator: SynthConfig | None,
    cfg: TrialConfig,
    memo: Memo,
) -> dict[str, pd.DataFrame]:
    """Per weight configuration, the trials of every pose of its `pick_poses.csv`, frames in its
    order (columns TRIAL_COLUMNS); each frame is loaded and its trial scene built once, and a
    pick several configurations chose is tried once (the store)."""
    code = code_and_libraries_sha256(TRIAL_CODE)
    by_frame = {name: dict(tuple(table.groupby("frame_id", sort=False))) for name, table in poses.items()}
    frame_ids = list(dict.fromkeys(frame_id for frames in by_frame.values() for frame_id in frames))
    rows: dict[str, dict[str, list[dict]]] = {name: {} for name in poses}
    for frame_id in tqdm(frame_ids, desc="pick trials", unit="frame"):
        frame = load_frame(str(frame_id))
        scene = trial_scene(frame, object_poses(frame.frame_id), mesh, generator)
        for name, frames in by_frame.items():
            if frame_id in frames:
                rows[name][frame_id] = frame_trials(frame, pose_picks(frame, frames[frame_id]), scene, cfg, memo, code)
    return {
        name: pd.DataFrame([row for frame_id in frames for row in rows[name][frame_id]]).reindex(columns=TRIAL_COLUMNS)
        for name, frames in by_frame.items()
    }


def lift_panels(
    poses: pd.DataFrame,
    frame_ids: list[str],
    load_frame: Callable[[str], Frame],
    object_poses: Callable[[str], dict[int, Pose]],
    mesh: TriangleMesh,
    generator: SynthConfig | None,
    cfg: TrialConfig,
    memo: Memo,
) -> list[tuple[str, str, LiftSnapshots | None]]:
    """(frame id, choice, snapshots; None: no pose) of each pose of `pick_poses.csv` on `frame_ids`,
    tried again with snapshots before and after the lift (`binpick.trial.suction.lift_snapshots`)."""
    panels, code = [], code_and_libraries_sha256(TRIAL_CODE)
    for frame_id in tqdm(frame_ids, desc="lift snapshots", unit="frame"):
        frame = load_frame(frame_id)
        scene = trial_scene(frame, object_poses(frame_id), mesh, generator)
        scene_key = canonical(scene)
        for choice, _, pick in pose_picks(frame, poses[poses["frame_id"] == frame_id]):
            if pick is None:
                panels.append((frame_id, choice, None))
                continue
            key = trial_key(scene_key, pick, cfg, code)
            panels.append(
                (frame_id, choice, memo.get("lift_snapshots", key, partial(lift_snapshots, scene, pick, cfg)))
            )
    return panels


def oracle_instance(frame: Frame) -> int | None:
    """The most visible ground-truth object of a frame, the topmost among equals; None without one."""

    def key(instance) -> tuple[float, float]:
        depth = frame.depth_m[instance.mask]
        depth = depth[np.isfinite(depth)]
        return (-(instance.visible_fraction or 0.0), float(np.median(depth)) if depth.size else np.inf)

    instances = [i for i in frame.instances or () if i.mask.any()]
    return min(instances, key=key).instance_id if instances else None


def oracle_trials(
    frame_ids: list[str],
    load_frame: Callable[[str], Frame],
    object_poses: Callable[[str], dict[int, Pose]],
    mesh: TriangleMesh,
    generator: SynthConfig | None,
    pick_cfg: PickConfig,
    cfg: TrialConfig,
    memo: Memo,
) -> pd.DataFrame:
    """The oracle's trial per frame with ground truth (columns TRIAL_COLUMNS, choice ORACLE)."""
    rows, code = [], code_and_libraries_sha256(TRIAL_CODE)
    for frame_id in tqdm(frame_ids, desc="oracle trials", unit="frame"):
        frame = load_frame(frame_id)
        chosen = oracle_instance(frame)
        if chosen is None:
            continue
        mask = next(i.mask for i in frame.instances if i.instance_id == chosen)
        pose = pick_pose(frame, mask, pick_cfg)
        pick = (
            world_pick(frame.camera_to_world, pose.point_m, pose.normal, chosen) if isinstance(pose, PickPose) else None
        )
        scene = trial_scene(frame, object_poses(frame_id), mesh, generator)
        rows += frame_trials(frame, [(ORACLE, chosen, pick)], scene, cfg, memo, code)
    return pd.DataFrame(rows).reindex(columns=TRIAL_COLUMNS)


def trial_summary(trials: pd.DataFrame) -> dict:
    """Per choice: trials, the success and wrong-object rates, the median disturbance (mm) of the
    trials that held a body, and the count of each outcome (zeros included); None where undefined."""
    summary = {}
    for choice, rows in trials.groupby("choice", sort=False):
        held = rows[rows["outcome"].isin(ATTACHED)]["disturbance_mm"]
        summary[choice] = {
            "trials": len(rows),
            "success_rate": float((rows["outcome"] == "success").mean()),
            "wrong_object_rate": float((rows["outcome"] == "wrong_object").mean()),
            "median_disturbance_mm": float(held.median()) if len(held) else None,
            "outcomes": {k: int((rows["outcome"] == k).sum()) for k in (*OUTCOMES, NO_POSE)},
        }
    return summary
