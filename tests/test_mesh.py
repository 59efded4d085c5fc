"""Meshes and poses: PLY reading (ASCII and binary), pose composition, the point-to-surface
error, and the pose conventions of the synthetic data checked with them."""

from pathlib import Path

import numpy as np
import pytest

from binpick.data.mesh import (
    Pose,
    TriangleMesh,
    closest_points_on_triangles,
    quaternion_wxyz_to_matrix,
    read_ply,
    surface_error,
    write_ply,
)
from binpick.data.sileane import SileaneDataset
from binpick.synth.generator import generate_dataset
from tests.conftest import composed
from tests.test_sileane import assert_error

# ---- PLY input

# A square pyramid: 5 vertices, a square base (one quad) and 4 triangular sides.
PYRAMID_VERTICES = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1.0]])
PYRAMID_POLYGONS = [[0, 3, 2, 1], [0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
PYRAMID_TRIANGLES = np.array([[0, 3, 2], [0, 2, 1], [0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])  # quad fanned from 0


def ply_header(fmt: str, n_vertices: int, vertex_properties: list[str], n_faces: int, face_list: str) -> bytes:
    lines = [
        "ply",
        f"format {fmt} 1.0",
        "comment written by the test",
        f"element vertex {n_vertices}",
        *(f"property {p}" for p in vertex_properties),
        f"element face {n_faces}",
        f"property list {face_list} vertex_indices",
        "end_header",
    ]
    return ("\n".join(lines) + "\n").encode("ascii")


def write_binary_pyramid(path: Path, face_list: str, polygons: list[list[int]]) -> None:
    """The pyramid as binary little-endian PLY: double x y z, float normals, uchar colour; faces `list <face_list>`."""
    vertex = np.zeros(
        len(PYRAMID_VERTICES),
        dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"), ("red", "u1")],
    )
    vertex["x"], vertex["y"], vertex["z"] = PYRAMID_VERTICES.T
    vertex["nz"], vertex["red"] = 1.0, 200
    index_type = {"uchar int": "<i4", "uchar uint": "<u4"}[face_list]
    faces = b"".join(bytes([len(p)]) + np.array(p, dtype=index_type).tobytes() for p in polygons)
    header = ply_header(
        "binary_little_endian",
        len(vertex),
        ["double x", "double y", "double z", "float nx", "float ny", "float nz", "uchar red"],
        len(polygons),
        face_list,
    )
    path.write_bytes(header + vertex.tobytes() + faces)


def test_read_ply_returns_what_write_ply_wrote(tmp_path: Path) -> None:
    mesh = TriangleMesh(
        np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, -0.0305]]),
        np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]),
    )
    write_ply(tmp_path / "mesh.ply", mesh)
    back = read_ply(tmp_path / "mesh.ply")
    np.testing.assert_allclose(back.vertices, mesh.vertices, atol=1e-6)  # write_ply keeps 6 decimals
    np.testing.assert_array_equal(back.faces, mesh.faces)
    assert back.vertices.dtype == np.float64 and back.faces.dtype == np.int64


def test_ascii_ply_extra_vertex_properties_are_skipped_and_quads_fanned(tmp_path: Path) -> None:
    header = ply_header(
        "ascii",
        5,
        ["float x", "float y", "float z", "float nx", "float ny", "float nz", "uchar red", "uchar green", "uchar blue"],
        5,
        "uchar int",
    )
    vertex_lines = "".join(f"{x} {y} {z} 0 0 1 255 128 0\n" for x, y, z in PYRAMID_VERTICES)
    face_lines = "".join(f"{len(p)} " + " ".join(map(str, p)) + "\n" for p in PYRAMID_POLYGONS)
    (tmp_path / "pyramid.ply").write_bytes(header + (vertex_lines + "\n" + face_lines).encode())
    mesh = read_ply(tmp_path / "pyramid.ply")
    np.testing.assert_array_equal(mesh.vertices, PYRAMID_VERTICES)
    np.testing.assert_array_equal(mesh.faces, PYRAMID_TRIANGLES)


@pytest.mark.parametrize("face_list", ["uchar int", "uchar uint"])
@pytest.mark.parametrize(
    "polygons",
    [PYRAMID_POLYGONS, [[0, 3, 2], [0, 2, 1], *PYRAMID_POLYGONS[1:]]],
    ids=["quad_and_triangles", "triangles_only"],
)
def test_binary_ply_reads_back_what_the_test_packed(tmp_path: Path, face_list: str, polygons: list[list[int]]) -> None:
    write_binary_pyramid(tmp_path / "pyramid.ply", face_list, polygons)
    mesh = read_ply(tmp_path / "pyramid.ply")
    np.testing.assert_array_equal(mesh.vertices, PYRAMID_VERTICES)
    np.testing.assert_array_equal(mesh.faces, PYRAMID_TRIANGLES)


def ascii_triangle(n_faces: int = 1, face: str = "3 0 1 2", fmt: str = "ascii") -> bytes:
    """A one-triangle PLY (3 vertices) with `n_faces` declared and the face line `face`."""
    header = ply_header(fmt, 3, ["float x", "float y", "float z"], n_faces, "uchar int")
    return header + f"0 0 0\n1 0 0\n0 1 0\n{face}\n".encode()


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (b"solid cube\nfacet normal 0 0 1\n", "not a PLY file"),
        (ascii_triangle(fmt="binary_big_endian"), "unsupported PLY format 'binary_big_endian'"),
        (ascii_triangle()[:40], "truncated PLY header: no 'end_header' line"),
        (ascii_triangle(n_faces=2), "truncated PLY file: 2 face lines declared, 1 found"),
        (ascii_triangle(face="3 0 1 3"), "face index 3 out of range for 3 vertices"),
        (ascii_triangle(face="3 0 -1 2"), "face index -1 out of range for 3 vertices"),
        (ascii_triangle(face="4 0 1 2"), "face 0 declares 4 vertices and lists 3"),
        (ascii_triangle(face="2 0 1"), "face 0 has 2 vertices, a polygon needs at least 3"),
        (ascii_triangle(n_faces=0, face=""), "no faces"),
        (
            ply_header("ascii", 1, ["float x", "float y", "float z"], 0, "uchar int").replace(
                b"element face 0\nproperty list uchar int vertex_indices\n", b""
            )
            + b"0 0 0\n",
            "no faces",
        ),
        (ascii_triangle().replace(b"float z", b"quaternion z"), "unknown property type 'quaternion'"),
    ],
    ids=[
        "stl",
        "big_endian",
        "header_cut",
        "body_cut",
        "index_too_large",
        "index_negative",
        "count_mismatch",
        "two_vertex_face",
        "zero_faces",
        "no_face_element",
        "unknown_type",
    ],
)
def test_bad_ascii_ply_gives_a_dataset_error(tmp_path: Path, content: bytes, problem: str) -> None:
    (tmp_path / "bad.ply").write_bytes(content)
    assert_error("bad.ply", problem, lambda: read_ply(tmp_path / "bad.ply"))


@pytest.mark.parametrize(
    ("cut", "problem"),
    [
        (3, "truncated PLY file: face 4 needs 12 bytes"),
        (100, "truncated PLY file: vertex data (5 records) needs 185 bytes"),
    ],
)
def test_truncated_binary_ply_gives_a_dataset_error(tmp_path: Path, cut: int, problem: str) -> None:
    path = tmp_path / "cut.ply"
    write_binary_pyramid(path, "uchar int", PYRAMID_POLYGONS)
    path.write_bytes(path.read_bytes()[:-cut])
    assert_error("cut.ply", problem, lambda: read_ply(path))


def test_binary_ply_face_index_out_of_range_gives_a_dataset_error(tmp_path: Path) -> None:
    write_binary_pyramid(tmp_path / "bad.ply", "uchar uint", [*PYRAMID_POLYGONS, [0, 1, 7]])
    assert_error("bad.ply", "face index 7 out of range for 5 vertices", lambda: read_ply(tmp_path / "bad.ply"))


def test_missing_ply_file_gives_a_dataset_error(tmp_path: Path) -> None:
    assert_error("absent.ply", "cannot be read", lambda: read_ply(tmp_path / "absent.ply"))


# ---- poses

ROTATED = Pose(quaternion_wxyz_to_matrix(np.array([0.9, 0.2, -0.3, 0.25])), np.array([0.1, -0.05, 0.8]))
OTHER = Pose(quaternion_wxyz_to_matrix(np.array([0.3, -0.6, 0.1, 0.7])), np.array([-0.2, 0.3, 0.05]))


def test_pose_composition_applies_the_right_pose_first_and_matches_the_matrices() -> None:
    points = np.array([[0.0, 0.0, 0.0], [0.1, -0.2, 0.3]])
    composed_pose = ROTATED @ OTHER
    np.testing.assert_allclose(composed_pose.apply(points), ROTATED.apply(OTHER.apply(points)), atol=1e-15)
    np.testing.assert_allclose(composed_pose.matrix, ROTATED.matrix @ OTHER.matrix, atol=1e-15)
    np.testing.assert_allclose((ROTATED @ ROTATED.inverse()).matrix, np.eye(4), atol=1e-15)


def test_pose_matrix_is_homogeneous_form_of_r_and_t() -> None:
    m = ROTATED.matrix
    assert m.shape == (4, 4) and m.dtype == np.float64
    np.testing.assert_array_equal(m[:3, :3], ROTATED.R)
    np.testing.assert_array_equal(m[:3, 3], ROTATED.t)
    np.testing.assert_array_equal(m[3], [0, 0, 0, 1])


# ---- point to posed surface


def unit_cube() -> TriangleMesh:
    """The cube [0, 1]^3 metres, 12 triangles counter-clockwise seen from outside."""
    vertices = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=np.float64)  # index 4x+2y+z
    quads = [
        [0, 2, 6, 4],
        [1, 5, 7, 3],
        [0, 4, 5, 1],
        [2, 3, 7, 6],
        [0, 1, 3, 2],
        [4, 6, 7, 5],
    ]  # z-, z+, y-, y+, x-, x+
    return TriangleMesh(vertices, np.array([t for a, b, c, d in quads for t in ([a, b, c], [a, c, d])]))


def test_unit_cube_triangles_face_outwards() -> None:
    corners = unit_cube().vertices[unit_cube().faces]
    volume = np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])).sum() / 6
    assert volume == pytest.approx(1.0)  # +1: outward; -1 would mean inward


IDENTITY = Pose(np.eye(3), np.zeros(3))


@pytest.mark.parametrize(
    ("point", "normal", "distance", "angle"),
    [
        ([0.5, 0.5, 1.3], [0, 0, 1], 0.3, 0.0),  # above the top face centre
        ([0.5, 0.5, 1.3], [0, 0, -1], 0.3, 180.0),  # the same, normal flipped
        ([0.5, 0.5, 1.3], [1, 0, 0], 0.3, 90.0),
        ([0.5, 0.5, 0.9], [0, 0, 1], 0.1, 0.0),  # inside, nearest the top face
        ([1.2, 0.5, 1.3], [0, 0, 1], np.hypot(0.2, 0.3), 0.0),  # edge x = z = 1; equally near x+ and z+
        ([1.2, 0.5, 1.3], [1, 0, 0], np.hypot(0.2, 0.3), 0.0),
        ([1.2, 0.5, 1.3], [1, 0, 1] / np.sqrt(2), np.hypot(0.2, 0.3), 45.0),
        ([1.1, 1.2, 1.3], [0, 1, 0], np.sqrt(0.01 + 0.04 + 0.09), 0.0),  # vertex (1, 1, 1)
        ([-0.5, -0.5, -0.5], [-1, -1, -1] / np.sqrt(3), np.sqrt(0.75), np.degrees(np.arccos(1 / np.sqrt(3)))),
    ],
    ids=[
        "face",
        "face_flipped",
        "face_sideways",
        "inside",
        "edge_top",
        "edge_side",
        "edge_between",
        "vertex",
        "vertex_origin",
    ],
)
def test_surface_error_on_the_unit_cube(point: list[float], normal: list[float], distance: float, angle: float) -> None:
    d, a = surface_error(unit_cube(), IDENTITY, np.array(point), np.array(normal))
    assert d == pytest.approx(distance, abs=1e-12)
    assert a == pytest.approx(angle, abs=1e-6)


@pytest.mark.parametrize(
    ("point", "normal"), [([0.5, 0.5, 1.3], [0, 0, 1]), ([1.2, 0.5, 1.3], [1, 0, 0]), ([0.5, -0.25, 0.4], [0, 0, -1])]
)
def test_surface_error_of_a_posed_cube_is_that_of_the_cube_in_its_own_frame(
    point: list[float], normal: list[float]
) -> None:
    expected = surface_error(unit_cube(), IDENTITY, np.array(point), np.array(normal))
    posed = surface_error(unit_cube(), ROTATED, ROTATED.apply(np.array([point]))[0], ROTATED.R @ np.array(normal))
    np.testing.assert_allclose(posed, expected, atol=1e-9)
    unposed = surface_error(unit_cube(), IDENTITY, ROTATED.apply(np.array([point]))[0], ROTATED.R @ np.array(normal))
    assert abs(unposed[0] - expected[0]) > 0.05 or abs(unposed[1] - expected[1]) > 5  # the pose matters


def test_closest_point_lies_on_its_triangle_and_is_no_farther_than_any_sampled_point() -> None:
    rng = np.random.default_rng(0)
    a, b, c = rng.normal(size=(3, 300, 3))
    point = np.array([0.3, -0.2, 0.1])
    closest = closest_points_on_triangles(point, a, b, c)
    edges = np.stack([b - a, c - a], axis=2)  # (M, 3, 2)
    uv = np.linalg.solve(edges.transpose(0, 2, 1) @ edges, (edges.transpose(0, 2, 1) @ (closest - a)[:, :, None]))[
        ..., 0
    ]
    np.testing.assert_allclose(np.einsum("mij,mj->mi", edges, uv), closest - a, atol=1e-9)  # in the triangle's plane
    assert (uv >= -1e-9).all() and (uv.sum(axis=1) <= 1 + 1e-9).all()  # within the triangle
    s = np.linspace(0, 1, 61)
    u, v = np.meshgrid(s, s)
    inside = u + v <= 1
    samples = a[:, None] + u[inside][None, :, None] * (b - a)[:, None] + v[inside][None, :, None] * (c - a)[:, None]
    sampled = np.linalg.norm(samples - point, axis=2).min(axis=1)
    assert (np.linalg.norm(closest - point, axis=1) <= sampled + 1e-12).all()


def test_surface_error_refuses_a_zero_normal() -> None:
    with pytest.raises(ValueError, match="non-zero normal"):
        surface_error(unit_cube(), IDENTITY, np.array([0.5, 0.5, 2.0]), np.zeros(3))


# ---- the conventions of the synthetic data


@pytest.fixture(scope="module")
def synthetic_scene(tmp_path_factory: pytest.TempPathFactory) -> SileaneDataset:
    """One scene of the default synthetic config, written by the generator (under a second)."""
    root = tmp_path_factory.mktemp("synth_one") / "synthetic_bricks"
    generate_dataset(composed("synth.n_scenes=1").synth, root)
    return SileaneDataset(root)


def depth_normals(points_cam_m: np.ndarray) -> np.ndarray:
    """Unit normals (H, W, 3) of a camera-frame point image (H, W, 3) from central differences,
    turned towards the camera (NaN on the image border)."""
    normals = np.full(points_cam_m.shape, np.nan)
    du = points_cam_m[1:-1, 2:] - points_cam_m[1:-1, :-2]
    dv = points_cam_m[2:, 1:-1] - points_cam_m[:-2, 1:-1]
    n = np.cross(du, dv)
    n *= -np.sign(np.einsum("ijk,ijk->ij", n, points_cam_m[1:-1, 1:-1]))[..., None]  # seen surfaces face the camera
    normals[1:-1, 1:-1] = n / np.linalg.norm(n, axis=2, keepdims=True)
    return normals


def test_synthetic_depth_lies_on_the_mesh_posed_by_inverse_camera_pose_after_object_to_world(
    synthetic_scene: SileaneDataset,
) -> None:
    frame_id = synthetic_scene.frame_ids[0]
    frame = synthetic_scene.load(frame_id)
    gt = {o.segmentation_id: o for o in synthetic_scene.ground_truth(frame_id)}
    mesh = read_ply(synthetic_scene.root / "mesh.ply")
    instance = max(frame.instances, key=lambda i: i.mask.sum())
    mask = instance.mask.copy()
    mask[1:-1, 1:-1] &= (
        instance.mask[:-2, 1:-1] & instance.mask[2:, 1:-1] & instance.mask[1:-1, :-2] & instance.mask[1:-1, 2:]
    )
    v, u = np.nonzero(mask)  # pixels whose 4 neighbours are on the same brick
    v, u = v[:: max(1, len(v) // 300)], u[:: max(1, len(u) // 300)]
    k = frame.intrinsics
    grid_v, grid_u = np.mgrid[: k.height, : k.width]
    normals = depth_normals(k.backproject(grid_u, grid_v, frame.depth_gt_m))[v, u]
    points = k.backproject(u, v, frame.depth_gt_m[v, u])
    camera_to_world = Pose(frame.camera_to_world[:3, :3], frame.camera_to_world[:3, 3])
    object_to_world = gt[instance.instance_id].pose

    def median_errors(object_to_camera: Pose) -> np.ndarray:
        """(median distance m, median angle deg) of the sampled pixels to the mesh posed by `object_to_camera`."""
        return np.median([surface_error(mesh, object_to_camera, p, n) for p, n in zip(points, normals)], axis=0)

    distance, angle = median_errors(camera_to_world.inverse() @ object_to_world)
    assert distance < 0.001 and angle < 1.0, (distance, angle)  # measured: about 1 micrometre and 0.05 degrees
    # The other readings of the two poses do not fit: gt R, t map object to world, the camera pose camera to world.
    assert median_errors(camera_to_world.inverse() @ object_to_world.inverse())[0] > 0.01
    assert median_errors(camera_to_world @ object_to_world)[0] > 0.01
