"""The BOP loader and writer: the generator's scenes written in both formats read back the same,
the BOP files as bop_toolkit defines them, and every broken input a DatasetError naming the file.

One small dataset (3 scenes of 160x120 pixels, the default camera scaled down) is generated
once per format with the same seed for the module; the tests that break files edit a copy.
"""

import dataclasses
import gzip
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest

from binpick.core.config import ConfigValueError
from binpick.core.errors import DatasetError
from binpick.core.memo import Memo
from binpick.data.bop import DEPTH_SCALE_MM, MM_PER_M, BopDataset, bounding_box
from binpick.data.datasets import open_dataset, open_dataset_folder
from binpick.data.images import read_png
from binpick.data.mesh import read_ply
from binpick.data.sileane import MESH_FILE, SileaneDataset
from binpick.picking.evaluation import ground_truth_geometry
from binpick.synth.generator import BOP_SPLIT, generate_dataset
from binpick.trial.evaluation import oracle_trials
from tests.conftest import composed
from tests.test_synth import rasterize

CONFIG = composed("synth.n_scenes=3", "synth.width=160", "synth.height=120", "synth.focal_px=250").synth
SCENE = "000001"
# Depth tolerance between the two files: BOP stores depth at DEPTH_SCALE_MM (0.1 mm per unit,
# rounding up to 0.05 mm), Siléane in 65535 steps of the clip range (0.35 m: rounding up to
# 2.7 micrometres); both are written from the same float32 depth, which adds 0.1 micrometre.
DEPTH_TOLERANCE_M = DEPTH_SCALE_MM / MM_PER_M / 2 + (CONFIG.clip_m[1] - CONFIG.clip_m[0]) / 65535 / 2 + 1e-6
# camera_params.txt keeps 9 significant digits of the camera pose; the BOP files keep every digit.
CAMERA_POSE_TOLERANCE = 1e-8


@pytest.fixture(scope="module")
def both(tmp_path_factory: pytest.TempPathFactory) -> tuple[SileaneDataset, BopDataset]:
    root = tmp_path_factory.mktemp("bop")
    generate_dataset(CONFIG, root / "sileane")
    generate_dataset(dataclasses.replace(CONFIG, format="bop"), root / "bop")
    return SileaneDataset(root / "sileane"), BopDataset(root / "bop" / BOP_SPLIT)


@pytest.fixture
def split(both: tuple[SileaneDataset, BopDataset], tmp_path: Path) -> Path:
    """A copy of the generated BOP dataset; its split folder."""
    shutil.copytree(both[1].root.parent, tmp_path / "bop")
    return tmp_path / "bop" / BOP_SPLIT


def test_both_formats_hold_the_same_frames(both: tuple[SileaneDataset, BopDataset]) -> None:
    sileane, bop = both
    assert bop.frame_ids == [f"{SCENE}_{i:06d}" for i in range(CONFIG.n_scenes)] and len(bop) == len(sileane)
    for a, b in zip(sileane, bop, strict=True):
        assert b.intrinsics == a.intrinsics and b.depth_gt_m is None  # BOP has no ideal depth
        np.testing.assert_array_equal(b.rgb, a.rgb)
        np.testing.assert_array_equal(np.isnan(b.depth_m), np.isnan(a.depth_m))
        assert np.nanmax(np.abs(b.depth_m - a.depth_m)) <= DEPTH_TOLERANCE_M
        assert [i.instance_id for i in b.instances] == [i.instance_id for i in a.instances]
        for x, y in zip(a.instances, b.instances):
            np.testing.assert_array_equal(y.mask, x.mask)
            assert y.visible_fraction == x.visible_fraction  # exactly: both JSON files keep every digit
        np.testing.assert_allclose(b.camera_to_world, a.camera_to_world, rtol=0, atol=CAMERA_POSE_TOLERANCE)


def test_both_formats_hold_the_same_object_poses_and_mesh(both: tuple[SileaneDataset, BopDataset]) -> None:
    sileane, bop = both
    for a, b in zip(sileane.frame_ids, bop.frame_ids):
        camera_to_world = np.array(bop.load(b).camera_to_world)
        objects = bop.ground_truth(b)
        assert [o.instance_id for o in objects] == [o.segmentation_id for o in sileane.ground_truth(a)]
        for expected, obj in zip(sileane.ground_truth(a), objects):
            assert obj.obj_id == 1 and obj.visible_fraction == expected.visible_fraction
            np.testing.assert_allclose(obj.object_to_world.R, expected.pose.R, rtol=0, atol=1e-12)
            np.testing.assert_allclose(obj.object_to_world.t, expected.pose.t, rtol=0, atol=1e-12)
            np.testing.assert_allclose(
                camera_to_world @ obj.object_to_camera.matrix, expected.pose.matrix, rtol=0, atol=1e-12
            )
    mesh, expected = bop.mesh(1), read_ply(sileane.root / MESH_FILE)  # the .ply files keep 6 decimals: mm and m
    np.testing.assert_allclose(mesh.vertices, expected.vertices, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(mesh.faces, expected.faces)


def test_the_pick_and_trial_stages_get_the_same_ground_truth_from_both_formats(
    both: tuple[SileaneDataset, BopDataset], split: Path
) -> None:
    sileane, bop = both
    (sileane_poses, sileane_mesh), (bop_poses, bop_mesh) = ground_truth_geometry(sileane), ground_truth_geometry(bop)
    np.testing.assert_allclose(bop_mesh.vertices, sileane_mesh.vertices, rtol=0, atol=1e-6)
    for a, b in zip(sileane.frame_ids, bop.frame_ids):
        expected, poses = sileane_poses(a), bop_poses(b)
        assert sorted(poses) == sorted(expected)
        for instance_id, pose in poses.items():
            np.testing.assert_allclose(pose.matrix, expected[instance_id].matrix, rtol=0, atol=1e-12)
    shutil.copy(split.parent / "models" / "obj_000001.ply", split.parent / "models" / "obj_000002.ply")
    assert ground_truth_geometry(BopDataset(split))[1] is None  # two object kinds: no one mesh to simulate


def test_the_oracle_trials_of_both_formats_agree_in_the_generators_bin(tmp_path: Path) -> None:
    """The BOP copy of the generator's scenes is rebuilt in the generator's bin as the Siléane one is
    (frames large enough for pick poses: 320 x 240 px at a focal length of 500 px)."""
    config = composed("synth.n_scenes=2", "synth.width=320", "synth.height=240", "synth.focal_px=500")
    generate_dataset(config.synth, tmp_path / "sileane")
    generate_dataset(dataclasses.replace(config.synth, format="bop"), tmp_path / "bop")
    outcomes = []
    for dataset in (SileaneDataset(tmp_path / "sileane"), BopDataset(tmp_path / "bop" / BOP_SPLIT)):
        object_poses, mesh = ground_truth_geometry(dataset)
        trials = oracle_trials(
            dataset.frame_ids,
            dataset.load,
            object_poses,
            mesh,
            config.synth,
            config.pick,
            config.trial,
            Memo(tmp_path / type(dataset).__name__),
        )
        outcomes.append(trials[["matched_id", "outcome"]].values.tolist())
    assert outcomes[0] == outcomes[1] and any(outcome == "success" for _, outcome in outcomes[0]), outcomes


def test_the_bop_files_are_what_bop_toolkit_computes(both: tuple[SileaneDataset, BopDataset]) -> None:
    """scene_gt_info.json's counts, fraction and boxes follow from the masks; mask/ is the whole
    silhouette of the posed mesh; models_info.json and camera.json describe the mesh and the camera."""
    _, bop = both
    folder = bop.root / SCENE
    info = json.loads((folder / "scene_gt_info.json").read_text())
    mesh, cut_by_border = bop.mesh(1), 0
    for frame_id in bop.frame_ids:
        im_id, frame = int(frame_id.split("_")[1]), bop.load(frame_id)
        for obj, entry in zip(bop.ground_truth(frame_id), info[str(im_id)], strict=True):
            full = read_png(folder / "mask" / f"{im_id:06d}_{obj.instance_id - 1:06d}.png") > 0
            visible = read_png(folder / "mask_visib" / f"{im_id:06d}_{obj.instance_id - 1:06d}.png") > 0
            assert not (visible & ~full).any() and entry["px_count_visib"] == visible.sum()
            assert entry["visib_fract"] == entry["px_count_visib"] / entry["px_count_all"]
            assert entry["px_count_valid"] == (full & np.isfinite(frame.depth_m)).sum()
            assert entry["bbox_visib"] == bounding_box(visible) and entry["px_count_all"] >= full.sum()
            cut_by_border += entry["px_count_all"] > full.sum()  # the silhouette goes on beyond the image
            projected = rasterize(
                frame.intrinsics.project(obj.object_to_camera.apply(mesh.vertices)), mesh.faces, full.shape
            )
            assert (projected & full).sum() / (projected | full).sum() >= 0.95
    assert cut_by_border > 0
    models_info = json.loads((bop.models / "models_info.json").read_text())["1"]
    assert [models_info[f"size_{a}"] for a in "xyz"] == pytest.approx([s * MM_PER_M for s in CONFIG.brick_size_m])
    assert models_info["diameter"] == pytest.approx(np.linalg.norm(CONFIG.brick_size_m) * MM_PER_M)
    camera = json.loads((bop.root.parent / "camera.json").read_text())
    assert (camera["width"], camera["height"], camera["fx"]) == (CONFIG.width, CONFIG.height, CONFIG.focal_px)


def test_the_generator_replaces_a_dataset_of_the_other_format(tmp_path: Path) -> None:
    config = dataclasses.replace(CONFIG, n_scenes=1)
    generate_dataset(config, tmp_path / "out")
    generate_dataset(dataclasses.replace(config, format="bop"), tmp_path / "out")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "camera.json",
        "generator.json",
        "models",
        BOP_SPLIT,
    ]
    generate_dataset(config, tmp_path / "out")
    assert (tmp_path / "out" / MESH_FILE).is_file() and not (tmp_path / "out" / BOP_SPLIT).exists()


def test_bounding_box_is_bop_toolkits() -> None:
    mask = np.zeros((10, 12), dtype=bool)
    mask[2:5, 3:9] = True
    assert bounding_box(mask) == [3, 2, 5, 2] and bounding_box(mask, (-4, 10)) == [-1, 12, 5, 2]
    assert bounding_box(np.zeros((3, 3), dtype=bool)) == [-1, -1, -1, -1]


def test_scenes_select_what_is_read(split: Path) -> None:
    shutil.copytree(split / SCENE, split / "000004")
    (split / "notes").mkdir()  # not a scene folder
    assert len(BopDataset(split)) == 2 * CONFIG.n_scenes
    assert BopDataset(split, [4]).frame_ids == [f"000004_{i:06d}" for i in range(CONFIG.n_scenes)]
    assert BopDataset(split, [4, 1]).frame_ids[0] == f"{SCENE}_000000"  # scene order, whatever the list's
    assert_error(
        "000002",
        "scene 2 of dataset.scenes is not in the split (its scenes: [1, 4])",
        lambda: BopDataset(split, [1, 2]),
    )


def test_the_bop_dataset_option_composes_and_opens(split: Path) -> None:
    config = composed("dataset=bop", f"dataset.root={split}", "dataset.scenes=[1]")
    assert (config.dataset.format, config.dataset.scenes) == ("bop", [1])
    dataset = open_dataset(config.dataset)
    assert isinstance(dataset, BopDataset) and len(dataset) == CONFIG.n_scenes
    assert isinstance(open_dataset_folder(split), BopDataset)
    assert Path(config.dataset.models).resolve() == (split.parent / "models").resolve() == dataset.models.resolve()
    with pytest.raises(ConfigValueError, match="config value dataset[.]scenes: only a BOP dataset has scenes"):
        composed("dataset=sileane", f"dataset.root={split}", "dataset.scenes=[1]")
    with pytest.raises(ConfigValueError, match="config value dataset[.]scenes: must be distinct"):
        composed("dataset=bop", f"dataset.root={split}", "dataset.scenes=[1,1]")
    with pytest.raises(ConfigValueError, match="config value synth[.]format"):
        composed("synth.format=tiff")


def test_the_meshes_are_read_where_dataset_models_says(split: Path, tmp_path: Path) -> None:
    """The folder DVC tracks for the pick and trial stages is the one the loader reads."""
    shutil.move(split.parent / "models", tmp_path / "meshes")
    moved = composed("dataset=bop", f"dataset.root={split}", f"dataset.models={tmp_path / 'meshes'}").dataset
    assert ground_truth_geometry(open_dataset(moved))[1] is not None
    assert ground_truth_geometry(open_dataset(composed("dataset=bop", f"dataset.root={split}").dataset))[1] is None
    with pytest.raises(
        ConfigValueError,
        match="config value dataset[.]models: only a BOP dataset keeps its models "
        "outside its root [(]format 'sileane' needs dataset.root",
    ):
        composed("dataset=sileane", f"dataset.root={split}", f"dataset.models={tmp_path / 'meshes'}")


def test_gray_jpeg_images_and_hidden_objects(split: Path) -> None:
    """An image in gray/ as .jpg is read as three equal channels; an object with an empty
    visible mask and visib_fract 0 has no instance but keeps its ground truth entry."""
    folder = split / SCENE
    gray = cv2.cvtColor(cv2.imread(str(folder / "rgb" / "000000.png")), cv2.COLOR_BGR2GRAY)
    shutil.rmtree(folder / "rgb")
    (folder / "gray").mkdir()
    cv2.imwrite(str(folder / "gray" / "000000.jpg"), gray)
    cv2.imwrite(str(folder / "mask_visib" / "000000_000000.png"), np.zeros_like(gray))
    edit_json(folder / "scene_gt_info.json", lambda d: d["0"][0].update(visib_fract=0.0))
    dataset = BopDataset(split, [1])
    frame = dataset.load(f"{SCENE}_000000")
    assert (frame.rgb[..., 0] == frame.rgb[..., 2]).all() and np.abs(frame.rgb[..., 0] - gray.astype(int)).mean() < 3
    assert (
        1 not in [i.instance_id for i in frame.instances] and dataset.ground_truth(frame.frame_id)[0].instance_id == 1
    )


def test_without_scene_gt_there_is_no_ground_truth_and_without_gt_info_no_visibility(split: Path) -> None:
    (split / SCENE / "scene_gt_info.json").unlink()
    assert {i.visible_fraction for i in BopDataset(split).load(f"{SCENE}_000000").instances} == {None}
    (split / SCENE / "scene_gt.json").unlink()
    dataset = BopDataset(split)
    assert dataset.load(f"{SCENE}_000000").instances is None and dataset.ground_truth(f"{SCENE}_000000") == []


def test_camera_pose_is_none_without_cam_r_w2c(split: Path) -> None:
    edit_json(
        split / SCENE / "scene_camera.json",
        lambda d: [e.pop(k) for e in d.values() for k in ("cam_R_w2c", "cam_t_w2c")],
    )
    dataset = BopDataset(split)
    assert dataset.load(f"{SCENE}_000000").camera_to_world is None
    assert dataset.ground_truth(f"{SCENE}_000000")[0].object_to_world is None


# ---- broken input: each a DatasetError naming the file and the problem ----


def assert_error(path_part: str, problem_part: str, load: Callable) -> None:
    with pytest.raises(DatasetError) as info:
        load()
    assert path_part in str(info.value.path), str(info.value)
    assert problem_part in info.value.problem, str(info.value)


def edit_json(path: Path, change: Callable[[dict], object]) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def first_camera(change: Callable[[dict], object]) -> Callable[[Path], None]:
    return lambda folder: edit_json(folder / "scene_camera.json", lambda d: change(d["0"]))


def first_gt(name: str, change: Callable[[dict], object]) -> Callable[[Path], None]:
    return lambda folder: edit_json(folder / name, lambda d: change(d["0"][1]))


def gzipped(name: str, keep_plain: bool = False, data: bytes | None = None) -> Callable[[Path], None]:
    """Write the scene file `name` as `name.gz` (its bytes gzip-compressed, or `data` as they are)."""

    def edit(folder: Path) -> None:
        plain = folder / name
        (folder / f"{name}.gz").write_bytes(gzip.compress(plain.read_bytes()) if data is None else data)
        if not keep_plain:
            plain.unlink()

    return edit


def fisheye_cam_model(entry: dict, keep_cam_k: bool) -> None:
    """BOP24's camera model of a fisheye stream (HOT3D's Aria cameras), instead of or beside cam_K."""
    k = entry["cam_K"] if keep_cam_k else entry.pop("cam_K")
    entry["cam_model"] = {
        "projection_model_type": "CameraModelType.FISHEYE624",
        "projection_params": [k[0], k[2], k[5]],
    }


def shrink(path: str) -> Callable[[Path], None]:
    """Cut the last row off an image of the scene."""
    return lambda folder: cv2.imwrite(str(folder / path), cv2.imread(str(folder / path), cv2.IMREAD_UNCHANGED)[:-1])


BROKEN = {  # what is done to scene 000001: (edit, path part, problem part)
    "no_scene_camera": (lambda f: (f / "scene_camera.json").unlink(), "scene_camera.json", "file not found"),
    "scene_camera_not_json": (
        lambda f: (f / "scene_camera.json").write_text('{"0": {'),
        "scene_camera.json",
        "not valid JSON",
    ),
    "scene_camera_a_list": (
        lambda f: (f / "scene_camera.json").write_text("[]"),
        "scene_camera.json",
        "expected a JSON object keyed by image id",
    ),
    "image_id_not_a_number": (
        lambda f: edit_json(f / "scene_camera.json", lambda d: d.update(first=d["0"])),
        "scene_camera.json",
        "key(s) 'first' are not image ids",
    ),
    "no_cam_k": (first_camera(lambda e: e.pop("cam_K")), "scene_camera.json", "image 0: missing key(s): cam_K"),
    "cam_k_short": (
        first_camera(lambda e: e["cam_K"].pop()),
        "scene_camera.json",
        "image 0: cam_K must be a list of 9 numbers",
    ),
    "cam_k_skew": (first_camera(lambda e: e["cam_K"].__setitem__(1, 0.5)), "scene_camera.json", "no skew"),
    "cam_k_string": (
        first_camera(lambda e: e["cam_K"].__setitem__(0, "250")),
        "scene_camera.json",
        "image 0: cam_K[0] must be a finite number, got '250'",
    ),
    "fx_zero": (
        first_camera(lambda e: e["cam_K"].__setitem__(0, 0)),
        "scene_camera.json",
        "image 0: cam_K[0] (fx) must be a finite number > 0",
    ),
    "depth_scale_zero": (
        first_camera(lambda e: e.update(depth_scale=0)),
        "scene_camera.json",
        "image 0: depth_scale must be a depth unit from 0.001 to 10 mm, got 0",
    ),
    # values accepted before, which made every depth or pixel ray after them wrong
    "depth_scale_huge": (
        first_camera(lambda e: e.update(depth_scale=1e30)),
        "scene_camera.json",
        "image 0: depth_scale must be a depth unit from 0.001 to 10 mm, got 1e+30",
    ),
    "fx_huge": (
        first_camera(lambda e: e["cam_K"].__setitem__(0, 1e308)),
        "rgb/000000.png",
        "cam_K[0] (fx) = 1e+308 px gives a field of view of",
    ),
    "principal_point_outside": (
        first_camera(lambda e: e["cam_K"].__setitem__(2, -5000.0)),
        "rgb/000000.png",
        "cam_K[2] (cx) = -5000 px: the principal point lies outside the image (0 to 160 px)",
    ),
    "cam_model_fisheye": (
        first_camera(lambda e: fisheye_cam_model(e, keep_cam_k=False)),
        "scene_camera.json",
        "image 0: the camera is a cam_model of projection 'CameraModelType.FISHEYE624', not a pinhole camera",
    ),
    "cam_model_fisheye_beside_cam_k": (  # cam_K would be read as if the images were pinhole ones
        first_camera(lambda e: fisheye_cam_model(e, keep_cam_k=True)),
        "scene_camera.json",
        "not a pinhole camera",
    ),
    "scene_gt_json_and_gz": (
        gzipped("scene_gt.json", keep_plain=True),
        "scene_gt.json",
        "both scene_gt.json and scene_gt.json.gz are present (they may differ): remove one",
    ),
    "scene_gt_gz_corrupt": (gzipped("scene_gt.json", data=b"not gzip"), "scene_gt.json.gz", "not a readable gzip file"),
    "rotation_without_translation": (
        first_camera(lambda e: e.pop("cam_t_w2c")),
        "scene_camera.json",
        "image 0: cam_R_w2c is given without cam_t_w2c",
    ),
    "not_a_rotation": (
        first_camera(lambda e: e["cam_R_w2c"].__setitem__(0, 2.0)),
        "scene_camera.json",
        "image 0: cam_R_w2c is not a rotation",
    ),
    "gt_no_obj_id": (
        first_gt("scene_gt.json", lambda e: e.pop("obj_id")),
        "scene_gt.json",
        "image 0, entry 1: missing key(s): obj_id",
    ),
    "gt_obj_id_zero": (
        first_gt("scene_gt.json", lambda e: e.update(obj_id=0)),
        "scene_gt.json",
        "image 0, entry 1: obj_id must be a positive integer",
    ),
    "gt_translation_short": (
        first_gt("scene_gt.json", lambda e: e["cam_t_m2c"].pop()),
        "scene_gt.json",
        "image 0, entry 1: cam_t_m2c must be a list of 3 numbers",
    ),
    "gt_image_missing": (
        lambda f: edit_json(f / "scene_gt.json", lambda d: d.pop("0")),
        "scene_gt.json",
        "no entry for image 0 (scene_camera.json lists it)",
    ),
    "gt_not_a_list": (
        lambda f: edit_json(f / "scene_gt.json", lambda d: d.update({"0": {}})),
        "scene_gt.json",
        "image 0: expected a list of ground-truth entries",
    ),
    "gt_info_fraction": (
        first_gt("scene_gt_info.json", lambda e: e.update(visib_fract=1.5)),
        "scene_gt_info.json",
        "image 0, entry 1: visib_fract must be a finite number in [0, 1], got 1.5",
    ),
    "gt_info_no_fraction": (
        first_gt("scene_gt_info.json", lambda e: e.pop("visib_fract")),
        "scene_gt_info.json",
        "image 0, entry 1: missing key(s): visib_fract",
    ),
    "gt_info_short": (
        lambda f: edit_json(f / "scene_gt_info.json", lambda d: d["0"].pop()),
        "scene_gt_info.json",
        "image 0 has",
    ),
    "no_rgb": (
        lambda f: (f / "rgb" / "000000.png").unlink(),
        "rgb/000000.png",
        "image 0 of scene 1 has no rgb or gray",
    ),
    "corrupt_rgb": (
        lambda f: (f / "rgb" / "000000.png").write_bytes(b"not a png"),
        "rgb/000000.png",
        "not a readable PNG image",
    ),
    "no_depth": (
        lambda f: (f / "depth" / "000000.png").unlink(),
        "depth/000000.png",
        "image 0 of scene 1 has no depth",
    ),
    "depth_size": (shrink("depth/000000.png"), "depth/000000.png", "depth is 160x119, rgb/000000.png is 160x120"),
    "depth_8_bit": (
        lambda f: cv2.imwrite(str(f / "depth" / "000000.png"), np.zeros((120, 160), np.uint8)),
        "depth/000000.png",
        "8-bit",
    ),
    "no_mask_visib": (
        lambda f: (f / "mask_visib" / "000000_000001.png").unlink(),
        "mask_visib/000000_000001.png",
        "file not found",
    ),
    "mask_visib_size": (
        shrink("mask_visib/000000_000001.png"),
        "mask_visib/000000_000001.png",
        "mask is 160x119, rgb/000000.png is 160x120",
    ),
    "mask_visib_empty": (
        lambda f: cv2.imwrite(str(f / "mask_visib" / "000000_000001.png"), np.zeros((120, 160), np.uint8)),
        "mask_visib/000000_000001.png",
        "the mask is empty, but scene_gt_info.json gives the object",
    ),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_input_is_a_dataset_error_naming_the_file(split: Path, case: str) -> None:
    edit, path_part, problem_part = BROKEN[case]
    edit(split / SCENE)
    assert_error(path_part, problem_part, lambda: [BopDataset(split).load(f) for f in BopDataset(split).frame_ids])


def test_wrong_folders_are_dataset_errors(split: Path, tmp_path: Path) -> None:
    assert_error(
        "000001",
        "is a BOP scene folder (it holds scene_camera.json): give the split folder",
        lambda: BopDataset(split / SCENE),
    )
    (tmp_path / "empty").mkdir()
    assert_error("empty", "not a BOP split folder", lambda: BopDataset(tmp_path / "empty"))
    assert_error("nowhere", "does not exist", lambda: BopDataset(tmp_path / "nowhere"))
    assert_error(
        "bop",
        "not a BOP split folder: it holds no scene folder (a 6-digit name) (a BOP dataset folder: "
        "give one of its splits, test)",
        lambda: BopDataset(split.parent),
    )
    edit_json(split / SCENE / "scene_camera.json", lambda d: d.clear())
    assert_error(BOP_SPLIT, "empty dataset", lambda: BopDataset(split))


def test_unknown_frame_and_missing_mesh_are_dataset_errors(split: Path) -> None:
    dataset = BopDataset(split)
    assert_error(BOP_SPLIT, "no frame 'brick_0_000' in the dataset", lambda: dataset.load("brick_0_000"))
    assert_error("models/obj_000002.ply", "cannot be read", lambda: dataset.mesh(2))


def test_gzip_compressed_scene_files_read_as_the_plain_ones(split: Path, tmp_path: Path) -> None:
    """scene_camera.json.gz, scene_gt.json.gz and scene_gt_info.json.gz (the ground truth was
    silently absent with the last two, and the split unreadable with the first)."""
    plain = BopDataset(split)
    packed_split = tmp_path / "packed" / BOP_SPLIT
    shutil.copytree(split.parent, packed_split.parent)
    for name in ("scene_camera.json", "scene_gt.json", "scene_gt_info.json"):
        gzipped(name)(packed_split / SCENE)
    assert open_dataset_folder(packed_split).frame_ids == plain.frame_ids
    packed = BopDataset(packed_split)
    for frame_id in plain.frame_ids:
        a, b = plain.load(frame_id), packed.load(frame_id)
        assert a.intrinsics == b.intrinsics and np.array_equal(a.camera_to_world, b.camera_to_world)
        assert [i.visible_fraction for i in a.instances] == [i.visible_fraction for i in b.instances]
        assert len(b.instances) > 0
        assert [(o.obj_id, o.object_to_camera.matrix.tolist()) for o in plain.ground_truth(frame_id)] == [
            (o.obj_id, o.object_to_camera.matrix.tolist()) for o in packed.ground_truth(frame_id)
        ]


def test_an_object_without_a_model_is_refused_not_given_another_objects_mesh(split: Path) -> None:
    first_gt("scene_gt.json", lambda e: e.update(obj_id=2))(split / "000001")
    dataset = open_dataset(composed("dataset=bop", f"dataset.root={split}").dataset)
    object_poses, mesh = ground_truth_geometry(dataset)
    assert mesh is not None
    with pytest.raises(DatasetError, match=r"names obj_id \[2\] without a model here \(only obj_000001.ply\)"):
        object_poses(dataset.frame_ids[0])
