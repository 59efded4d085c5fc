"""The synthetic bricks generator: geometry consistent with the Siléane conventions, determinism, dataset properties.

One small dataset (3 scenes of the default config) is generated once for the module and
read back through `SileaneDataset`, so every check goes through the files as written.
"""

import dataclasses
import hashlib
import json
from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import pytest

from binpick.core.errors import DatasetError
from binpick.core.frame import Frame
from binpick.data.mesh import TriangleMesh
from binpick.data.sileane import GroundTruthObject, SileaneDataset
from binpick.synth.generator import (
    GENERATOR_SETTINGS_FILE,
    WALL_THICKNESS_M,
    brick_mesh,
    generate_dataset,
    require_generated_with,
)
from tests.conftest import composed

CONFIG = composed("synth.n_scenes=3").synth  # conf/synth/default.yaml with 3 scenes


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> SileaneDataset:
    root = tmp_path_factory.mktemp("synth") / "synthetic_bricks"
    (root / "rgb").mkdir(parents=True)
    (root / "rgb" / "brick_0_099.PNG").write_bytes(b"a scene of an earlier, larger run")
    generate_dataset(CONFIG, root)
    return SileaneDataset(root)


def read_written_ply(path: Path) -> TriangleMesh:
    """The mesh of an ASCII PLY as `write_ply` writes it: header, `x y z` lines, `3 a b c` lines."""
    lines = Path(path).read_text().splitlines()
    end = lines.index("end_header")
    counts = {parts[1]: int(parts[2]) for parts in map(str.split, lines[:end]) if parts[0] == "element"}
    body = lines[end + 1 :]
    vertices = np.array([line.split() for line in body[: counts["vertex"]]], dtype=np.float64)
    faces = np.array(
        [line.split() for line in body[counts["vertex"] : counts["vertex"] + counts["face"]]], dtype=np.int64
    )
    assert (faces[:, 0] == 3).all()  # triangles only
    return TriangleMesh(vertices, faces[:, 1:])


@pytest.fixture(scope="module")
def mesh(dataset: SileaneDataset) -> TriangleMesh:
    return read_written_ply(dataset.root / "mesh.ply")


def frames_with_gt(dataset: SileaneDataset) -> list[tuple[Frame, dict[int, GroundTruthObject]]]:
    return [(dataset.load(i), {o.segmentation_id: o for o in dataset.ground_truth(i)}) for i in dataset.frame_ids]


def world_points(dataset: SileaneDataset, u: np.ndarray, v: np.ndarray, z_m: np.ndarray) -> np.ndarray:
    """World points (N, 3) of pixels (u, v) with depth z."""
    return dataset.camera.camera_to_world.apply(dataset.camera.intrinsics.backproject(u, v, z_m))


def project_world(dataset: SileaneDataset, points_world_m: np.ndarray) -> np.ndarray:
    """Pixel coordinates (N, 2) of world points (N, 3)."""
    return dataset.camera.intrinsics.project(dataset.camera.camera_to_world.inverse().apply(points_world_m))


def rasterize(
    uv: np.ndarray, faces: np.ndarray, shape: tuple[int, int], origin: tuple[int, int] = (0, 0)
) -> np.ndarray:
    """(H, W) bool: pixels whose integer coordinates (u, v) = origin + (column, row) lie in a projected triangle.

    This is the sampling that `Intrinsics.project` defines (pixel (u, v) is the point (u, v)).
    cv2.fillPoly cannot be used for the comparison: it also fills pixels that the outline
    merely touches, growing each mask by about half a pixel (IoU about 0.96 on bricks).
    """
    mask = np.zeros(shape, dtype=bool)
    points = uv - np.asarray(origin, dtype=np.float64)
    for a, b, c in points[faces]:
        area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        if abs(area) < 1e-12:
            continue
        lo = np.maximum(np.ceil(np.minimum(np.minimum(a, b), c)).astype(int), 0)
        hi = np.minimum(np.floor(np.maximum(np.maximum(a, b), c)).astype(int), [shape[1] - 1, shape[0] - 1])
        if np.any(lo > hi):
            continue
        us, vs = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
        inside = np.ones(us.shape, dtype=bool)
        for p, q in ((a, b), (b, c), (c, a)):
            inside &= ((q[0] - p[0]) * (vs - p[1]) - (q[1] - p[1]) * (us - p[0])) * np.sign(area) >= 0
        mask[vs[inside], us[inside]] = True
    return mask


def touches_border(mask: np.ndarray) -> bool:
    return bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())


def test_brick_mesh_is_closed_outward_and_holed() -> None:
    sx, sy, sz = CONFIG.brick_size_m
    mesh = brick_mesh(CONFIG.brick_size_m, CONFIG.n_holes, CONFIG.hole_radius_m)
    edges = Counter((int(a), int(b)) for f in mesh.faces for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])))
    assert all(n == 1 and edges[(b, a)] == 1 for (a, b), n in edges.items())  # closed, consistently oriented
    corners = mesh.vertices[mesh.faces]
    volume = np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])).sum() / 6
    expected = sx * sy * sz - CONFIG.n_holes * np.pi * CONFIG.hole_radius_m**2 * sz
    assert volume == pytest.approx(expected, rel=0.01)  # positive: normals point outwards
    np.testing.assert_allclose(mesh.vertices.min(axis=0), [-sx / 2, -sy / 2, -sz / 2])
    np.testing.assert_allclose(mesh.vertices.max(axis=0), [sx / 2, sy / 2, sz / 2])


def test_written_mesh_and_camera(dataset: SileaneDataset, mesh: TriangleMesh) -> None:
    written = brick_mesh(CONFIG.brick_size_m, CONFIG.n_holes, CONFIG.hole_radius_m)
    np.testing.assert_allclose(mesh.vertices, written.vertices, atol=1e-6)
    np.testing.assert_array_equal(mesh.faces, written.faces)
    camera = dataset.camera
    assert (camera.intrinsics.width, camera.intrinsics.height) == (CONFIG.width, CONFIG.height)
    assert abs(np.dot(camera.rotation_wxyz, [0.0, 1.0, 0.0, 0.0])) > 0.99  # looking down
    assert camera.camera_to_world.R[:, 2] @ [0.0, 0.0, -1.0] > 0.99  # optical axis points down


def test_floor_pixels_back_project_to_the_bin_floor(dataset: SileaneDataset) -> None:
    ix, iy = (s / 2 - 0.01 for s in CONFIG.bin_inner_size_m)
    floor = np.array([[-ix, -iy, 0.0], [ix, -iy, 0.0], [ix, iy, 0.0], [-ix, iy, 0.0]])
    polygon = np.zeros((CONFIG.height, CONFIG.width), dtype=np.uint8)
    cv2.fillPoly(polygon, [np.round(project_world(dataset, floor)).astype(np.int32)], 1)
    for frame in dataset:
        bricks = np.any([i.mask for i in frame.instances], axis=0)
        v, u = np.nonzero((polygon > 0) & ~bricks)
        assert len(u) > 50_000
        heights = world_points(dataset, u, v, frame.depth_gt_m[v, u])[:, 2]
        assert np.abs(heights).max() < 0.001  # the bin floor is the world plane z = 0


def test_wall_tops_are_in_view_at_their_height(dataset: SileaneDataset) -> None:
    ix, iy, t = CONFIG.bin_inner_size_m[0] / 2, CONFIG.bin_inner_size_m[1] / 2, WALL_THICKNESS_M
    tops = np.array([[ix + t / 2, 0.0, 0.0], [-ix - t / 2, 0.0, 0.0], [0.0, -iy - t / 2, 0.0]])
    tops[:, 2] = CONFIG.bin_wall_height_m
    u, v = np.round(project_world(dataset, tops)).astype(int).T
    assert np.all((u >= 0) & (u < CONFIG.width) & (v >= 0) & (v < CONFIG.height))
    for frame in dataset:
        heights = world_points(dataset, u, v, frame.depth_gt_m[v, u])[:, 2]
        np.testing.assert_allclose(heights, CONFIG.bin_wall_height_m, atol=0.001)


def test_unoccluded_bricks_project_onto_their_masks_and_depth(dataset: SileaneDataset, mesh: TriangleMesh) -> None:
    sx, sy, sz = CONFIG.brick_size_m
    hole_x = -sx / 2 + sx / CONFIG.n_holes * (np.arange(CONFIG.n_holes) + 0.5)
    checked = 0
    for frame, gt in frames_with_gt(dataset):
        for instance in frame.instances:
            pose = gt[instance.instance_id].pose
            if instance.visible_fraction < 0.99 or touches_border(instance.mask):
                continue
            projected = rasterize(project_world(dataset, pose.apply(mesh.vertices)), mesh.faces, instance.mask.shape)
            iou = (projected & instance.mask).sum() / (projected | instance.mask).sum()
            assert iou >= 0.99, (frame.frame_id, instance.instance_id, iou)
            v, u = np.nonzero(instance.mask)
            x, y, z = pose.inverse().apply(world_points(dataset, u, v, frame.depth_gt_m[v, u])).T
            to_surface = np.min(
                [sx / 2 - np.abs(x), sy / 2 - np.abs(y), sz / 2 - np.abs(z)]
                + [np.abs(np.hypot(x - hx, y) - CONFIG.hole_radius_m) for hx in hole_x],
                axis=0,
            )  # distance to the nearest face plane or hole cylinder, for points inside the block
            assert np.all(np.abs([x, y, z]) <= np.array([[sx], [sy], [sz]]) / 2 + 0.0005)
            assert np.abs(to_surface).max() < 0.0005  # 0.1 mm of it is the holes' polygon approximation
            checked += 1
    assert checked >= 3


def test_visible_fraction_is_visible_share_of_the_full_silhouette(dataset: SileaneDataset, mesh: TriangleMesh) -> None:
    margin = 200  # pixels of the canvas beyond each image border, where cut-off bricks continue
    shape = (CONFIG.height + 2 * margin, CONFIG.width + 2 * margin)
    cut_by_border = []
    for frame, gt in frames_with_gt(dataset):
        for instance in frame.instances:
            pose = gt[instance.instance_id].pose
            full = rasterize(project_world(dataset, pose.apply(mesh.vertices)), mesh.faces, shape, (-margin, -margin))
            assert instance.mask.sum() / full.sum() == pytest.approx(instance.visible_fraction, abs=0.005)
            if touches_border(instance.mask):
                cut_by_border.append(instance.visible_fraction)
    assert cut_by_border and min(cut_by_border) < 0.99  # the off-image part counts as not visible


def test_dataset_properties(dataset: SileaneDataset) -> None:
    assert not (dataset.root / "rgb" / "brick_0_099.PNG").exists()  # the previous dataset is deleted
    assert dataset.frame_ids == ["brick_0_000", "brick_0_001", "brick_0_002"]
    any_at_border = False
    for frame, gt in frames_with_gt(dataset):
        assert CONFIG.min_bricks <= len(gt) <= CONFIG.max_bricks
        assert sorted(gt) == list(range(1, len(gt) + 1))
        fractions = [o.visible_fraction for o in gt.values()]
        assert all(0.0 <= f <= 1.0 for f in fractions)
        assert max(fractions) == 1.0  # someone is on top
        background = ~np.any([i.mask for i in frame.instances], axis=0)
        assert background.mean() > 0.5  # walls, floor and table take most of the image
        assert np.isfinite(frame.depth_gt_m).all()
        missing = np.isnan(frame.depth_m).mean()
        assert 0.01 <= missing <= 0.1, missing
        valid = np.isfinite(frame.depth_m)
        z = frame.depth_gt_m[valid].astype(np.float64)
        sigma = CONFIG.noise_sigma_m + CONFIG.noise_sigma_quadratic_per_m * z**2
        noise = frame.depth_m[valid] - z
        assert abs(noise.mean()) < 0.0001
        assert noise.std() == pytest.approx(np.sqrt(np.mean(sigma**2)), rel=0.05)
        any_at_border |= any(touches_border(i.mask) for i in frame.instances)
    assert any_at_border


def digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_same_seed_gives_identical_files_and_another_seed_differs(tmp_path: Path) -> None:
    config = dataclasses.replace(CONFIG, n_scenes=2, seed=7)
    first, second, other = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    generate_dataset(config, first)
    generate_dataset(config, second)
    generate_dataset(dataclasses.replace(config, seed=8), other)
    assert digest(first) == digest(second)
    changed = {k for k, h in digest(other).items() if digest(first)[k] != h}
    assert changed == set(digest(first)) - {"mesh.ply", "camera_params.txt"}


def test_the_folder_records_the_settings_it_was_generated_with(tmp_path: Path) -> None:
    """What the stages that rebuild its scenes depend on (dvc.yaml) and check their `synth` against."""
    config = dataclasses.replace(CONFIG, n_scenes=1, out_dir=str(tmp_path / "bricks"))
    generate_dataset(config, tmp_path / "bricks")
    settings = tmp_path / "bricks" / GENERATOR_SETTINGS_FILE
    assert json.loads(settings.read_text()) == json.loads(json.dumps(dataclasses.asdict(config)))
    require_generated_with(config)
    with pytest.raises(DatasetError, match=r"generated with other synth settings \(light_scale, seed\): run the synth"):
        require_generated_with(dataclasses.replace(config, seed=5, light_scale=0.5))
    generate_dataset(dataclasses.replace(config, seed=5), tmp_path / "bricks")  # the file is the dataset's own
    require_generated_with(dataclasses.replace(config, seed=5))
    settings.unlink()
    with pytest.raises(DatasetError, match="file not found"):
        require_generated_with(config)


def test_a_folder_with_other_content_is_not_deleted(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("not a dataset")
    with pytest.raises(ValueError, match="notes.txt"):
        generate_dataset(CONFIG, tmp_path)
    assert (tmp_path / "notes.txt").exists()


def test_inverted_brick_range_is_refused() -> None:
    with pytest.raises(ValueError, match="synth.min_bricks"):
        dataclasses.replace(CONFIG, min_bricks=5, max_bricks=4)
