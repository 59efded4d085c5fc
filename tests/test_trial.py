"""The physics pick trial on hand-built scenes, and the surroundings it rebuilds from depth."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from binpick.core.config import TrialConfig
from binpick.core.frame import Frame, Instance, Intrinsics
from binpick.core.memo import Memo
from binpick.data.mesh import Pose, TriangleMesh, quaternion_wxyz_to_matrix
from binpick.trial.evaluation import generator_scenes
from binpick.trial.suction import (
    HEIGHTFIELD_CELL_M,
    Heightfield,
    SuctionPick,
    TrialScene,
    fill_under_objects,
    lift_snapshots,
    mesh_volume_m3,
    run_trial,
    static_surroundings,
)
from tests.conftest import composed
from tests.test_mesh import unit_cube

CFG: TrialConfig = composed().trial
SIZE = np.array([0.10, 0.05, 0.03])  # a brick, metres
BRICK = TriangleMesh(unit_cube().vertices * SIZE - SIZE / 2, unit_cube().faces)  # centred on its origin
FLOOR = Heightfield(np.array([-0.3, -0.3]), np.zeros((150, 150)))  # a flat floor at z = 0, 0.6 m square
DOWN = np.array([0.0, 0.0, -1.0])


def on_floor(x: float = 0.0, y: float = 0.0, z: float = SIZE[2] / 2, yaw_deg: float = 0.0) -> Pose:
    half = np.radians(yaw_deg) / 2
    return Pose(quaternion_wxyz_to_matrix(np.array([np.cos(half), 0, 0, np.sin(half)])), np.array([x, y, z]))


def test_a_free_brick_on_the_floor_is_picked_and_lifted() -> None:
    scene = TrialScene(BRICK, {1: on_floor()}, FLOOR)
    result = run_trial(scene, SuctionPick(np.array([0.0, 0.0, SIZE[2]]), DOWN, 1), CFG)
    assert result.outcome == "success" and result.attached_id == 1
    assert result.lift_mm == pytest.approx(CFG.lift_height_mm, abs=CFG.lifted_tolerance_mm)
    assert result.seal_angle_deg < 3 and result.settle_moved == () and result.disturbance_mm == 0.0


def test_a_brick_under_another_fails_by_force_or_drag() -> None:
    top = on_floor(z=SIZE[2] * 1.5, yaw_deg=90)  # across the middle of the lower brick
    scene = TrialScene(BRICK, {1: on_floor(), 2: top}, FLOOR)
    end = np.array([0.04, 0.0, SIZE[2]])  # the lower brick's exposed end
    result = run_trial(scene, SuctionPick(end, DOWN, 1), CFG)
    assert result.attached_id == 1 and result.outcome in ("force_exceeded", "dragged_others")
    assert (
        result.disturbance_mm > CFG.max_disturbance_mm or result.lift_mm < CFG.lift_height_mm - CFG.lifted_tolerance_mm
    )


def test_a_pick_on_the_floor_attaches_nothing_and_neither_a_tilted_surface_nor_a_cup_over_an_edge_seals() -> None:
    scene = TrialScene(BRICK, {1: on_floor()}, FLOOR)
    tilted = np.array([np.sin(np.radians(40)), 0.0, -np.cos(np.radians(40))])
    floor, tilt, over_edge, matched_elsewhere = (
        run_trial(scene, pick, CFG)
        for pick in (
            SuctionPick(np.array([0.2, 0.2, 0.0]), DOWN, 1),
            SuctionPick(np.array([0.0, 0.0, SIZE[2]]), tilted, 1),
            SuctionPick(np.array([SIZE[0] / 2 - 0.002, 0.0, SIZE[2]]), DOWN, 1),  # the cup over the end's edge
            SuctionPick(np.array([0.0, 0.0, SIZE[2]]), DOWN, 7),
        )
    )
    assert floor.outcome == "no_contact" and floor.attached_id is None and np.isnan(floor.lift_mm)
    assert tilt.outcome == "no_seal" and tilt.seal_angle_deg == pytest.approx(40, abs=1)
    assert over_edge.outcome == "no_seal" and over_edge.seal_angle_deg < 3
    assert matched_elsewhere.outcome == "wrong_object"


def test_the_trial_is_deterministic() -> None:
    scene = TrialScene(BRICK, {1: on_floor(), 2: on_floor(z=SIZE[2] * 1.5, yaw_deg=90)}, FLOOR)
    pick = SuctionPick(np.array([0.04, 0.0, SIZE[2]]), DOWN, 1)
    assert run_trial(scene, pick, CFG) == run_trial(scene, pick, CFG)


def test_the_lift_snapshots_show_the_matched_brick_risen_and_the_figure_draws_them() -> None:
    scene = TrialScene(BRICK, {1: on_floor(), 2: on_floor(x=0.15)}, FLOOR)
    shots = lift_snapshots(scene, SuctionPick(np.array([0.0, 0.0, SIZE[2]]), DOWN, 1), CFG)
    assert shots.outcome == "success" and shots.before.shape == shots.after.shape == (240, 320, 3)

    def green_rows(image: np.ndarray) -> np.ndarray:
        r, g, b = (image[:, :, i].astype(int) for i in range(3))
        return np.nonzero(((g > r + 40) & (g > b + 40)).any(axis=1))[0]  # the matched brick is drawn green

    before, after = green_rows(shots.before), green_rows(shots.after)
    assert before.size and after.size and after.mean() < before.mean() - 20  # higher in the image: lifted
    from binpick.trial.figures import lift_figure

    figure = lift_figure([("f", "best", shots), ("f", "topmost", None)], "final")
    assert len([ax for ax in figure.axes if ax.images]) == 2  # the best pick's two snapshots; topmost had no pose
    assert "success" in " ".join(ax.get_title() for ax in figure.axes)


def test_the_volume_of_a_box_mesh() -> None:
    assert mesh_volume_m3(BRICK) == pytest.approx(float(np.prod(SIZE)))


def test_the_surface_under_objects_is_the_lowest_beside_them() -> None:
    depth = np.full((5, 7), 1.0, np.float32)
    depth[:, 0] = 0.9  # a rim, nearer the camera, on the left
    holes = np.zeros_like(depth, bool)
    holes[1:4, 1:5] = True
    filled = fill_under_objects(depth, holes)
    assert filled[holes] == pytest.approx(1.0) and (filled[~holes] == depth[~holes]).all()


def test_the_surroundings_from_depth_are_the_floor_the_camera_saw() -> None:
    """A camera 1 m above a floor, looking down, with an object in the middle of the image."""
    k = Intrinsics(80, 60, 100.0, 100.0, 39.5, 29.5)
    camera_to_world = np.eye(4)
    camera_to_world[:3, :3], camera_to_world[2, 3] = np.diag([1.0, -1.0, -1.0]), 1.0
    depth = np.full((60, 80), 1.0, np.float32)
    mask = np.zeros((60, 80), bool)
    mask[20:40, 30:50] = True
    depth[mask] = 0.95  # the object's top, 5 cm above the floor
    frame = Frame(
        "f", np.zeros((60, 80, 3), np.uint8), depth, k, (Instance(1, mask, 1.0),), camera_to_world=camera_to_world
    )
    field = static_surroundings(frame, mask)
    assert np.abs(field.heights_m).max() < 1e-6  # the floor runs on under the object
    assert field.heights_m.shape[0] * HEIGHTFIELD_CELL_M == pytest.approx(
        79 / 100.0, abs=2 * HEIGHTFIELD_CELL_M
    )  # (W - 1) / fx


def test_trials_on_the_default_data_agree_with_the_report(pipeline_copy: Path) -> None:
    trials = pd.read_csv(pipeline_copy / "results" / "synthetic_bricks" / "geometric" / "trial" / "final" / "trial.csv")
    table = pd.read_csv(pipeline_copy / "reports" / "synthetic_bricks" / "tables" / "table11.csv")
    table = table.set_index("configuration")
    best = trials[trials["choice"] == "best"]
    n_scenes = yaml.safe_load((pipeline_copy / "params.yaml").read_text())["synth"]["n_scenes"]
    assert len(best) == n_scenes and table.loc["final", "pick_success"] == pytest.approx(
        (best["outcome"] == "success").mean()
    )
    oracle = pd.read_csv(pipeline_copy / "results" / "synthetic_bricks" / "oracle" / "trial.csv")
    assert table.loc["oracle: most visible, topmost object", "pick_success"] == pytest.approx(
        (oracle["outcome"] == "success").mean()
    )
    assert (trials["settle_max_mm"] < CFG.settle_tolerance_mm).mean() > 0.9  # the generator's own bin: the scene rests


def test_the_oracle_lifts_objects_of_another_generator_setting(tmp_path: Path) -> None:
    """Bigger, flatter bricks seen by another camera: the trial rebuilds them in the generator's
    bin from the scene's own files, and they rest and are lifted."""
    from binpick.data.sileane import SileaneDataset
    from binpick.picking.evaluation import ground_truth_geometry
    from binpick.synth.generator import generate_dataset
    from binpick.trial.evaluation import oracle_trials

    config = composed(
        "synth.n_scenes=2",
        "synth.brick_size_m=[0.12,0.06,0.025]",
        "synth.focal_px=900.0",
        "synth.camera_tilt_deg=6.0",
        "synth.seed=11",
    )
    generate_dataset(config.synth, tmp_path / "other")
    dataset = SileaneDataset(tmp_path / "other")
    object_poses, mesh = ground_truth_geometry(dataset)
    assert np.ptp(mesh.vertices[:, 2]) == pytest.approx(0.025)
    trials = oracle_trials(
        dataset.frame_ids, dataset.load, object_poses, mesh, config.synth, config.pick, config.trial, Memo(tmp_path)
    )
    assert len(trials) == 2 and (trials["settle_max_mm"] < CFG.settle_tolerance_mm).all()
    assert (trials["outcome"] == "success").sum() >= 1


def test_the_summary_counts_every_outcome_and_takes_disturbance_only_where_a_body_was_held() -> None:
    from binpick.trial.evaluation import trial_summary

    trials = pd.DataFrame(
        {
            "choice": ["best"] * 4,
            "outcome": ["success", "no_contact", "dragged_others", "no_pose"],
            "disturbance_mm": [1.0, 0.0, 30.0, np.nan],
        }
    )
    best = trial_summary(trials)["best"]
    assert best["trials"] == 4 and best["success_rate"] == 0.25 and best["median_disturbance_mm"] == 15.5
    assert best["outcomes"] == {
        "success": 1,
        "wrong_object": 0,
        "dragged_others": 1,
        "no_contact": 1,
        "no_seal": 0,
        "force_exceeded": 0,
        "no_pose": 1,
    }


def test_the_generators_own_scenes_are_known_in_either_format() -> None:
    """The trial rebuilds the generator's scenes in its bin whether they were written as Siléane or as BOP."""
    for overrides in (
        [],
        ["synth.format=bop", "synth.out_dir=data/bricks_bop", "dataset=bop", "dataset.root=data/bricks_bop/test"],
    ):
        config = composed(*overrides)
        assert generator_scenes(config.dataset, config.synth) is config.synth
    for overrides in (
        ["dataset=sileane", "dataset.root=/data/sileane/brick"],
        ["synth.format=bop", "synth.out_dir=data/bricks_bop", "dataset=bop", "dataset.root=/data/icbin/test"],
        ["dataset=bop", "dataset.root=data/synthetic_bricks"],
    ):  # the generator wrote Siléane there
        config = composed(*overrides)
        assert generator_scenes(config.dataset, config.synth) is None
