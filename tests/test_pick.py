"""The pick pose on hand-built depth maps, the single-frame pick, its JSON and the command."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
from pycocotools import mask as mask_utils

import binpick
from binpick.core.config import PickConfig
from binpick.core.frame import Frame, Instance, Intrinsics
from binpick.core.memo import Memo
from binpick.data.mesh import Pose
from binpick.picking.answer import SCHEMA, answer_json, overlay_image
from binpick.picking.evaluation import POSE_COLUMNS, chosen_pick_poses, pick_summary, pose_errors, pose_row
from binpick.picking.picker import Picker, pick_config
from binpick.picking.pose import NoPose, PickPose, pick_pose
from binpick.service.files import frame_files
from binpick.synth.generator import build_scene, render_scene, scene_frame
from tests.conftest import PROJECT, composed
from tests.test_mesh import unit_cube

K = Intrinsics(160, 120, 600.0, 600.0, 79.5, 59.5)
CFG = PickConfig(surface_tolerance_mm=2.0, disc_radius_mm=10.0, min_plane_points=30, top_k=5)
SHARED = PROJECT.parent / "shared" / "fixtures"


def plane_depth(normal: np.ndarray, point_m: np.ndarray) -> np.ndarray:
    """(H, W) depth of the plane through `point_m` with `normal`, seen by K."""
    v, u = np.mgrid[0 : K.height, 0 : K.width].astype(np.float64)
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)], axis=-1)
    return (normal @ point_m / (rays @ normal)).astype(np.float32)


def frame_of(depth: np.ndarray, camera_to_world: np.ndarray | None = None) -> Frame:
    return Frame("f", np.zeros((K.height, K.width, 3), np.uint8), depth, K, None, camera_to_world=camera_to_world)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


TILTED = np.array([0.2, -0.3, -1.0]) / np.linalg.norm([0.2, -0.3, -1.0])  # towards the camera
MASK = np.zeros((K.height, K.width), bool)
MASK[30:90, 40:120] = True


def test_a_tilted_plane_gives_its_normal_a_point_on_it_and_a_flatness_near_zero() -> None:
    centre = np.array([0.0, 0.0, 0.8])
    pose = pick_pose(frame_of(plane_depth(TILTED, centre)), MASK, CFG)
    assert isinstance(pose, PickPose)
    assert angle_deg(pose.normal, TILTED) < 0.2 and np.allclose(pose.approach, -pose.normal)
    assert abs((pose.point_m - centre) @ TILTED) < 1e-5  # on the plane
    assert pose.contact_px == (79, 59) or pose.contact_px == (80, 60)  # the farthest pixel from the outline
    assert pose.flatness_mm < 0.05 and pose.inliers == pose.plane_points
    assert pose.disc_radius_px == pytest.approx(0.010 * K.fx / pose.point_m[2], rel=0.02)
    assert pose.point_world_m is None


def test_flying_pixels_are_rejected_and_do_not_tilt_the_normal() -> None:
    depth = plane_depth(TILTED, np.array([0.0, 0.0, 0.8]))
    noisy = depth.copy()
    rng = np.random.default_rng(0)
    flying = rng.random(depth.shape) < 0.15
    noisy[flying] -= rng.uniform(0.01, 0.05, flying.sum()).astype(np.float32)
    clean = pick_pose(frame_of(depth), MASK, CFG)
    pose = pick_pose(frame_of(noisy), MASK, CFG)
    assert angle_deg(pose.normal, TILTED) < 0.5 and pose.inliers < 0.9 * pose.plane_points
    assert np.linalg.norm(pose.point_m - clean.point_m) < 0.001 and pose.flatness_mm < 0.1


def test_the_contact_point_avoids_depth_holes_and_the_mask_outline() -> None:
    depth = plane_depth(TILTED, np.array([0.0, 0.0, 0.8]))
    depth[50:70, 70:90] = np.nan  # a hole where the centre would be
    pose = pick_pose(frame_of(depth), MASK, CFG)
    u, v = pose.contact_px
    assert MASK[v, u] and np.isfinite(depth[v, u])
    assert min(u - 40, 119 - u, v - 30, 89 - v) >= 5 and not (70 <= u < 90 and 50 <= v < 70)


def test_a_merge_of_two_surfaces_is_picked_on_the_larger_one_away_from_the_step() -> None:
    upper = plane_depth(TILTED, np.array([0.0, 0.0, 0.8]))
    depth = np.where(np.arange(K.width) < 85, upper, upper + 0.03).astype(np.float32)  # a 3 cm step at u = 85
    pose = pick_pose(frame_of(depth), MASK, CFG)  # the mask spans u 40..119: 45 columns above, 35 below
    u, v = pose.contact_px
    assert u <= 85 - pose.disc_radius_px and angle_deg(pose.normal, TILTED) < 0.5
    assert pose.inliers == pose.plane_points and pose.flatness_mm < 0.05  # no point of the lower surface in the disc
    whole = pick_pose(frame_of(upper), MASK, CFG)
    assert whole.contact_px[0] > u + 5  # without the step the contact is the mask's middle


@pytest.mark.parametrize(("step_u", "on_top"), [(60, True), (50, False)])
def test_a_merge_is_picked_on_the_surface_on_top_where_the_cup_fits_on_it(step_u: int, on_top: bool) -> None:
    """The mask (u 40..119) spans a nearer surface left of `step_u` and one 3 cm farther, the larger,
    right of it. 20 columns leave room for the plane-fit disc (7.5 px at 0.8 m): the pick goes on
    top; 10 columns do not: it goes on the larger surface."""
    upper = plane_depth(TILTED, np.array([0.0, 0.0, 0.8]))
    depth = np.where(np.arange(K.width) < step_u, upper, upper + 0.03).astype(np.float32)
    pose = pick_pose(frame_of(depth), MASK, CFG)
    u, _ = pose.contact_px
    assert (u < step_u) == on_top
    assert pose.inliers == pose.plane_points and pose.flatness_mm < 0.05  # the disc holds one surface only


def test_the_floor_seen_through_a_hole_and_a_sloping_wall_are_not_part_of_the_surface() -> None:
    depth = plane_depth(TILTED, np.array([0.0, 0.0, 0.8]))
    v, u = np.mgrid[0 : K.height, 0 : K.width]
    hole = (u - 80) ** 2 + (v - 60) ** 2 <= 12**2  # where the contact would be
    depth[hole] += (0.035 * (1 - np.sqrt((u[hole] - 80) ** 2 + (v[hole] - 60) ** 2) / 12)).astype(np.float32)
    pose = pick_pose(frame_of(depth), MASK, CFG)  # the hole: a cone falling to 35 mm below the top, no step
    cu, cv = pose.contact_px
    assert (cu - 80) ** 2 + (cv - 60) ** 2 > (12 + pose.disc_radius_px - 1) ** 2
    assert angle_deg(pose.normal, TILTED) < 0.5 and pose.flatness_mm < 0.05


def test_a_mask_too_small_or_without_depth_has_no_pose_and_says_why() -> None:
    depth = plane_depth(TILTED, np.array([0.0, 0.0, 0.8]))
    tiny = np.zeros_like(MASK)
    tiny[10:14, 10:14] = True
    small = pick_pose(frame_of(depth), tiny, CFG)
    assert isinstance(small, NoPose) and "too little valid depth: 16 pixels" in small.reason
    holes = pick_pose(frame_of(np.full_like(depth, np.nan)), MASK, CFG)
    assert isinstance(holes, NoPose) and "0 pixels of 4800" in holes.reason


def test_the_world_frame_uses_the_camera_pose() -> None:
    rotation = cv2.Rodrigues(np.array([0.3, -0.2, 0.5]))[0]
    camera_to_world = np.eye(4)
    camera_to_world[:3, :3], camera_to_world[:3, 3] = rotation, [0.1, -0.2, 1.5]
    pose = pick_pose(frame_of(plane_depth(TILTED, np.array([0.0, 0.0, 0.8])), camera_to_world), MASK, CFG)
    assert np.allclose(pose.point_world_m, rotation @ pose.point_m + [0.1, -0.2, 1.5])
    assert np.allclose(pose.normal_world, rotation @ pose.normal) and np.allclose(
        pose.approach_world, -pose.normal_world
    )


def synthetic_scene_frame(index: int) -> Frame:
    """Frame `index` of the default data, generated here as the synth stage generates it and as
    its loader reads it once written (so the tests run on a clone where `make repro` has not run)."""
    live = build_scene(composed().synth, index)
    try:
        scene, _ = render_scene(live, live.rng)
        return scene_frame(live, scene, scene.name)
    finally:
        live.close()


@pytest.fixture(scope="module")
def synthetic_frame() -> Frame:
    """Frame brick_0_008 of the default data."""
    return synthetic_scene_frame(8)


def write_loose_files(frame: Frame, folder: Path, intrinsics_name: str) -> None:
    """`frame_files` written as `c.png`, `d.png` and `intrinsics_name` in `folder`."""
    files = frame_files(frame)
    for name, data in (("c.png", files["color"]), ("d.png", files["depth"]), (intrinsics_name, files["intrinsics"])):
        (folder / name).write_bytes(data)


def test_the_pick_measures_only_masks_through_the_pre_filter_and_ranks_as_the_score_stage(
    synthetic_frame: Frame,
) -> None:
    """The single-frame pick computes features for the masks the pre-filter keeps; its ranking
    is that of the features of every mask, as the features and score stages compute them."""
    from binpick.scoring.features import frame_entry, frame_features
    from binpick.scoring.scorer import candidates, ranked_candidates, weight_vector

    config = pick_config("final", "geometric", ["pick.top_k=5"])
    picker = Picker(config, "final")
    answer = picker(synthetic_frame)
    records = picker.propose(synthetic_frame)
    table, zero_area = frame_features(synthetic_frame, records, float("nan"))
    every = candidates(table, [frame_entry(synthetic_frame, len(records), zero_area)], config.filter, config.area)
    ranked = ranked_candidates(every, synthetic_frame.frame_id, weight_vector(config.weights), 5)
    assert answer.candidates == len(every.mask_id) < len(records) / 2  # most masks never reach the scoring
    assert [p.mask_id for p in answer.picks] == ranked["mask_id"].tolist()
    assert [p.score for p in answer.picks] == pytest.approx(ranked["score"].tolist())


def test_a_pick_answers_ranked_candidates_with_poses_and_valid_json(synthetic_frame: Frame) -> None:
    answer = Picker(pick_config("final", "geometric", ["pick.top_k=3"]), "final")(synthetic_frame)
    assert [p.rank for p in answer.picks] == [1, 2, 3] and answer.chosen is answer.picks[0]
    scores = [p.score for p in answer.picks]
    assert scores == sorted(scores)
    first = answer.picks[0]
    assert first.score == pytest.approx(sum(first.weighted.values()))
    result = json.loads(json.dumps(answer_json(answer)))
    assert result["schema"] == SCHEMA and result["status"] == "pick" and result["chosen_rank"] == 1
    decoded = mask_utils.decode(result["picks"][0]["mask"]).astype(bool)
    assert np.array_equal(decoded, first.mask) and result["frame"] == {"id": "brick_0_008", "width": 640, "height": 480}
    pose = result["picks"][0]["pose"]
    u, v = pose["contact_px"]
    assert first.mask[v, u] and len(pose["world"]["point_m"]) == 3  # Siléane data has a camera pose
    assert set(result["timings_s"]) == {"proposals", "features", "score", "pose"}
    assert 0.5 < pose["camera"]["point_m"][2] < 1.2 and pose["camera"]["normal"][2] < 0  # faces the camera
    image = overlay_image(synthetic_frame, answer)
    assert image.shape == synthetic_frame.rgb.shape and not np.array_equal(image[v, u], synthetic_frame.rgb[v, u])


def test_a_frame_without_depth_is_a_nothing_to_pick_answer(synthetic_frame: Frame) -> None:
    blind = Frame(
        "blind",
        synthetic_frame.rgb,
        np.full(synthetic_frame.shape, np.nan, np.float32),
        synthetic_frame.intrinsics,
        None,
    )
    answer = binpick.pick(blind, top_k=2)
    result = answer_json(answer)
    assert answer.chosen is None and result["status"] == "nothing_to_pick" and result["picks"] == []
    assert result["reason"].startswith("nothing to pick") and result["chosen_rank"] is None


def pick_command(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "binpick", "pick", *args], cwd=cwd, capture_output=True, text=True, timeout=300
    )


@pytest.mark.stage
def test_the_command_writes_the_json_and_the_overlay_from_loose_files(synthetic_frame: Frame, tmp_path: Path) -> None:
    write_loose_files(synthetic_frame, tmp_path, "i.json")
    result = pick_command(
        "--color",
        "c.png",
        "--depth",
        "d.png",
        "--intrinsics",
        "i.json",
        "--top-k",
        "2",
        "--out",
        "pick.json",
        "--overlay",
        "pick.png",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    answer = json.loads((tmp_path / "pick.json").read_text())
    assert answer["status"] == "pick" and len(answer["picks"]) == 2 and answer["picks"][0]["pose"]["world"] is None
    assert set(answer["timings_s"]) == {"load", "proposals", "features", "score", "pose", "total"}
    assert cv2.imread(str(tmp_path / "pick.png")).shape == (480, 640, 3)


@pytest.mark.stage
def test_loose_files_take_the_extrinsics_json_beside_the_intrinsics(synthetic_frame: Frame, tmp_path: Path) -> None:
    """As a capture folder does: the answer was in the camera frame only (world null), while
    `--dataset` on the same folder answered in the world frame."""
    write_loose_files(synthetic_frame, tmp_path, "intrinsics.json")
    (tmp_path / "extrinsics.json").write_text(json.dumps({"camera_to_world": synthetic_frame.camera_to_world.tolist()}))
    loose = ("--color", "c.png", "--depth", "d.png", "--intrinsics", "intrinsics.json", "--top-k", "1")
    result = pick_command(*loose, "--out", "pick.json", cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stderr.strip() == "pick: the camera pose is extrinsics.json (beside --intrinsics)"
    world = json.loads((tmp_path / "pick.json").read_text())["picks"][0]["pose"]["world"]
    (tmp_path / "color").mkdir()
    (tmp_path / "depth").mkdir()
    shutil.copy(tmp_path / "c.png", tmp_path / "color" / "c.png")
    shutil.copy(tmp_path / "d.png", tmp_path / "depth" / "c.png")
    folder = pick_command("--dataset", ".", "--frame", "c", "--top-k", "1", cwd=tmp_path)
    assert folder.returncode == 0, folder.stderr[-2000:]
    assert world is not None and world == json.loads(folder.stdout)["picks"][0]["pose"]["world"]
    refused = pick_command(*loose, "--out", "extrinsics.json", cwd=tmp_path)  # an input now: never overwritten
    assert refused.returncode == 2 and "is an input of the command" in refused.stderr


@pytest.mark.stage
def test_the_command_names_the_bad_file_in_one_line(tmp_path: Path) -> None:
    (tmp_path / "i.json").write_text('{"width": 640}')
    result = pick_command("--color", "c.png", "--depth", "d.png", "--intrinsics", "i.json", cwd=tmp_path)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.count("\n") == 1 and "i.json" in result.stderr and "missing key" in result.stderr
    result = pick_command("--dataset", str(tmp_path), "--frame", "x", cwd=tmp_path)
    assert result.returncode == 2 and "not a dataset folder" in result.stderr
    result = pick_command("--color", "c.png", "--depth", "d.png", cwd=tmp_path)  # no intrinsics: a usage error
    assert result.returncode == 2 and "give --color, --depth and --intrinsics" in result.stderr
    result = pick_command("--dataset", str(tmp_path), "--color", "c.png", "--frame", "x", cwd=tmp_path)
    assert result.returncode == 2 and "not both" in result.stderr
    result = pick_command("--dataset", str(tmp_path / "absent"), "--frame", "x", cwd=tmp_path)
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert "absent" in result.stderr and "does not exist" in result.stderr


@pytest.mark.parametrize(
    "folder, frame", [("sileane_real_clutter", "sileane_real_clutter"), ("osd_learn", "osd_learn0")]
)
@pytest.mark.stage
def test_the_command_picks_on_the_shared_real_frames(folder: str, frame: str, tmp_path: Path) -> None:
    if not (SHARED / folder).is_dir():
        pytest.skip(f"../shared/fixtures/{folder} is absent (a user's clone)")
    result = pick_command(
        "--dataset", str(SHARED / folder), "--frame", frame, "--out", "pick.json", "--overlay", "pick.png", cwd=tmp_path
    )
    assert result.returncode == 0, result.stderr[-2000:]
    answer = json.loads((tmp_path / "pick.json").read_text())
    assert answer["status"] == "pick", answer["reason"]
    pose = answer["picks"][answer["chosen_rank"] - 1]["pose"]
    assert abs(np.linalg.norm(pose["camera"]["normal"]) - 1) < 1e-9 and pose["flatness_mm"] >= 0
    assert (tmp_path / "pick.png").stat().st_size > 10_000


def test_pose_errors_against_a_posed_box_and_its_instance() -> None:
    """A camera 0.8 m above a 0.2 m box lying on the world origin: the top face is the plane z = 0.6 m."""

    cube = unit_cube()
    box = type(cube)(cube.vertices * 0.2 - [0.1, 0.1, 0.2], cube.faces)  # object frame: top face at z = 0
    flip = np.diag([1.0, -1.0, -1.0])  # camera looks down the world's -z
    camera_to_world = np.eye(4)
    camera_to_world[:3, :3], camera_to_world[:3, 3] = flip, [0.0, 0.0, 0.8]
    depth = np.full((K.height, K.width), 0.8, np.float32)  # the box top fills the view, 0.8 m from the camera
    instance = Instance(3, MASK.copy(), 1.0)
    frame = Frame(
        "f", np.zeros((K.height, K.width, 3), np.uint8), depth, K, (instance,), camera_to_world=camera_to_world
    )
    pose = pick_pose(frame, MASK, CFG)
    on_box = pose_errors(frame, pose, 3, Pose(np.eye(3), np.zeros(3)), box)
    assert on_box["on_object"] == 1.0 and on_box["surface_distance_mm"] < 1e-3 and on_box["normal_error_deg"] < 1e-3
    lifted = pose_errors(frame, pose, 3, Pose(np.eye(3), np.array([0.0, 0.0, 0.005])), box)  # the box 5 mm higher
    assert lifted["surface_distance_mm"] == pytest.approx(5.0, abs=1e-3)
    unmatched = pose_errors(frame, pose, -1, None, box)
    assert all(np.isnan(v) for v in unmatched.values())
    elsewhere = Instance(4, ~MASK, 1.0)
    other = Frame("f", frame.rgb, depth, K, (elsewhere,), camera_to_world=camera_to_world)
    assert pose_errors(other, pose, 4, None, None)["on_object"] == 0.0
    rows = [
        {**pose_row(frame, 0, 3, pose, Pose(np.eye(3), np.zeros(3)), box), "choice": "best"},
        {**pose_row(frame, 1, 3, NoPose("too little valid depth"), None, None), "choice": "topmost"},
    ]
    summary = pick_summary(pd.DataFrame(rows).reindex(columns=POSE_COLUMNS))
    assert summary["best"]["frames_with_pose"] == 1 and summary["best"]["contact_on_object_rate"] == 1.0
    assert summary["topmost"] == {
        "frames_with_pose": 0,
        "frames_no_pose": 1,
        "contact_on_object_rate": None,
        "median_surface_distance_mm": None,
        "median_normal_error_deg": None,
    }


def test_a_chosen_mask_is_posed_once_and_read_back_from_the_store_until_what_decides_it_changes(
    tmp_path: Path,
) -> None:
    """Two configurations choosing the same mask pose it once; a second run reads every row back
    without the frame's records; a frame whose depth changed, or other pick settings, pose again."""
    rle = mask_utils.encode(np.asfortranarray(MASK.astype(np.uint8)))
    records = [{"segmentation": {"size": list(rle["size"]), "counts": rle["counts"].decode()}}]
    depth = plane_depth(TILTED, np.array([0.0, 0.0, 0.8]))
    chosen = {n: pd.DataFrame({"frame_id": ["f"], "best_mask_id": [0], "topmost_mask_id": [0]}) for n in ("a", "b")}
    matched = pd.Series({("f", 0): -1})
    reads: list[str] = []

    def poses(frame: Frame, cfg: PickConfig, memo: Memo) -> dict[str, pd.DataFrame]:
        def load_records(frame: Frame) -> list:
            reads.append(frame.frame_id)
            return records

        return chosen_pick_poses(
            chosen, matched, lambda frame_id: frame, load_records, "proposer", lambda frame_id: {}, None, cfg, memo
        )

    memo = Memo(tmp_path)
    first = poses(frame_of(depth), CFG, memo)
    assert memo.misses["pick_pose"] == 1 and memo.hits["pick_pose"] == 0 and reads == ["f"]  # posed once
    assert list(first["a"]["choice"]) == ["best", "topmost"] and first["a"].equals(first["b"])
    assert first["a"]["normal_z"].notna().all() and first["a"]["no_pose_reason"].isna().all()
    again = Memo(tmp_path)
    assert poses(frame_of(depth), CFG, again)["a"].equals(first["a"]) and again.misses["pick_pose"] == 0
    assert reads == ["f"]  # read back without the records
    for frame, cfg in ((frame_of(depth + 0.01), CFG), (frame_of(depth), PickConfig(2.0, 10.0, 100_000, 5))):
        other = Memo(tmp_path)
        moved = poses(frame, cfg, other)["a"]
        assert other.misses["pick_pose"] == 1 and not moved.equals(first["a"])


def test_the_command_refuses_an_output_that_would_overwrite_an_input_or_the_other_output(tmp_path: Path) -> None:
    """Each refusal comes before any work (a usage error): nothing the command reads is lost."""
    from binpick.picking.cli import output_problem, parser

    for name in ("c.png", "d.png", "i.json"):
        (tmp_path / name).write_bytes(b"kept")
    (tmp_path / "folder").mkdir()
    (tmp_path / "link.png").symlink_to(tmp_path / "c.png")
    loose = ["--color", f"{tmp_path}/c.png", "--depth", f"{tmp_path}/d.png", "--intrinsics", f"{tmp_path}/i.json"]
    cases = {
        ("--out", f"{tmp_path}/c.png"): "is an input of the command",
        ("--overlay", f"{tmp_path}/d.png"): "is an input of the command",
        ("--overlay", f"{tmp_path}/link.png"): "is an input of the command",  # the colour image under another name
        ("--out", f"{tmp_path}/p.png", "--overlay", f"{tmp_path}/p.png"): "name one file",
        ("--out", f"{tmp_path}/folder"): "not a regular file",
        ("--out", "/dev/full"): "not a regular file",
        ("--overlay", f"{tmp_path}/pick.jpg"): "name it .png",
    }
    for extra, message in cases.items():
        problem = output_problem(parser().parse_args([*loose, *extra]))
        assert problem is not None and message in problem, (extra, problem)
    inside = parser().parse_args(["--dataset", str(tmp_path), "--frame", "x", "--out", f"{tmp_path}/sub/pick.json"])
    assert "lies in the --dataset folder" in output_problem(inside)
    fine = parser().parse_args([*loose, "--out", f"{tmp_path}/pick.json", "--overlay", f"{tmp_path}/pick.png"])
    assert output_problem(fine) is None
    assert all((tmp_path / name).read_bytes() == b"kept" for name in ("c.png", "d.png", "i.json"))


@pytest.mark.stage
def test_the_command_refuses_before_work_and_says_in_one_line_what_it_could_not_write(
    synthetic_frame: Frame, tmp_path: Path
) -> None:
    cv2.imwrite(str(tmp_path / "c.png"), cv2.cvtColor(synthetic_frame.rgb, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(tmp_path / "d.png"), np.nan_to_num(synthetic_frame.depth_m * 1000).round().astype(np.uint16))
    k = synthetic_frame.intrinsics
    intrinsics = {"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy}
    (tmp_path / "i.json").write_text(json.dumps({**intrinsics, "depth_scale": 0.001}))
    colour = (tmp_path / "c.png").read_bytes()
    loose = ("--color", "c.png", "--depth", "d.png", "--intrinsics", "i.json", "--top-k", "1")
    refused = pick_command(*loose, "--out", "c.png", cwd=tmp_path)
    assert refused.returncode == 2 and "is an input of the command" in refused.stderr
    assert (tmp_path / "c.png").read_bytes() == colour
    failed = pick_command(*loose, "--overlay", "o.png", "--out", "c.png/pick.json", cwd=tmp_path)  # c.png: no folder
    assert failed.returncode == 2 and failed.stderr.strip().count("\n") == 0, failed.stderr
    assert "pick: error: c.png/pick.json: cannot be written" in failed.stderr
    assert cv2.imread(str(tmp_path / "o.png")).shape == (480, 640, 3)  # the overlay, written first, is whole
    assert (tmp_path / "c.png").read_bytes() == colour and not list(tmp_path.glob(".*tmp-*"))
