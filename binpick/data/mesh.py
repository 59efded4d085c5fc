"""Triangle meshes and rigid poses: PLY input and output (the Siléane `mesh.ply`) and the
distance from a point to a posed mesh's surface."""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from binpick.core.errors import DatasetError


@dataclass(frozen=True)
class Pose:
    """A rigid transform `p_out = R p_in + t` (R: (3, 3) rotation, t: (3,) metres)."""

    R: np.ndarray
    t: np.ndarray

    def apply(self, points_m: np.ndarray) -> np.ndarray:
        """Transform points (N, 3) in metres."""
        return np.asarray(points_m, dtype=np.float64) @ self.R.T + self.t

    def inverse(self) -> "Pose":
        return Pose(self.R.T, -self.R.T @ self.t)

    def __matmul__(self, other: "Pose") -> "Pose":
        """The composition `self ∘ other`: `other` first, then `self`, as the product of their matrices.

        `(a_to_b @ c_to_a).apply(p) == a_to_b.apply(c_to_a.apply(p))`, e.g.
        `camera_to_world.inverse() @ object_to_world` is the object -> camera pose.
        """
        return Pose(self.R @ other.R, self.R @ other.t + self.t)

    @property
    def matrix(self) -> np.ndarray:
        """The (4, 4) float64 homogeneous form `[[R, t], [0, 0, 0, 1]]` (t in metres)."""
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = self.R, self.t
        return m


def quaternion_wxyz_to_matrix(q_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion given as (w, x, y, z); normalised first."""
    w, x, y, z = np.asarray(q_wxyz, dtype=np.float64) / np.linalg.norm(q_wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quaternion_xyzw(R: np.ndarray) -> tuple[float, float, float, float]:
    """pybullet (x, y, z, w) quaternion of a rotation matrix (3, 3), from its largest component (Shepperd)."""
    trace = np.trace(R)
    i = int(np.argmax([trace, R[0, 0], R[1, 1], R[2, 2]]))
    if i == 0:
        w = np.sqrt(1 + trace) / 2
        x, y, z = (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)
    elif i == 1:
        x = np.sqrt(1 + R[0, 0] - R[1, 1] - R[2, 2]) / 2
        w, y, z = (R[2, 1] - R[1, 2]) / (4 * x), (R[0, 1] + R[1, 0]) / (4 * x), (R[0, 2] + R[2, 0]) / (4 * x)
    elif i == 2:
        y = np.sqrt(1 - R[0, 0] + R[1, 1] - R[2, 2]) / 2
        w, x, z = (R[0, 2] - R[2, 0]) / (4 * y), (R[0, 1] + R[1, 0]) / (4 * y), (R[1, 2] + R[2, 1]) / (4 * y)
    else:
        z = np.sqrt(1 - R[0, 0] - R[1, 1] + R[2, 2]) / 2
        w, x, y = (R[1, 0] - R[0, 1]) / (4 * z), (R[0, 2] + R[2, 0]) / (4 * z), (R[1, 2] + R[2, 1]) / (4 * z)
    return float(x), float(y), float(z), float(w)


@dataclass(frozen=True)
class TriangleMesh:
    """Vertices (N, 3) in metres (object frame) and triangles (M, 3) as vertex indices."""

    vertices: np.ndarray
    faces: np.ndarray


def write_ply(path: Path, mesh: TriangleMesh) -> None:
    """Write an ASCII PLY triangle mesh."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = (
        "ply\nformat ascii 1.0\n"
        f"element vertex {len(mesh.vertices)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(mesh.faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    vertex_lines = "\n".join(f"{x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices)
    face_lines = "\n".join(f"3 {a} {b} {c}" for a, b, c in mesh.faces)
    path.write_text(header + vertex_lines + "\n" + face_lines + "\n")


# ---------------------------------------------------------------- PLY input

PLY_FORMATS = ("ascii", "binary_little_endian")
PLY_SCALAR_TYPES = {  # PLY type name -> numpy type code (byte order added for binary files)
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
PLY_FACE_LISTS = ("vertex_indices", "vertex_index")  # the names the face element's index list goes by
# A PLY body as read: vertices (N, 3) float64, vertex count per face (F,), all faces' indices concatenated.
_PlyBody = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class _PlyProperty:
    """One `property` line: a scalar (`count_type` None) or a list of `value_type` items."""

    name: str
    value_type: str  # numpy type code, e.g. "f4"
    count_type: str | None  # numpy type code of a list's length


@dataclass
class _PlyElement:
    """One `element` line and the properties that follow it."""

    name: str
    count: int
    properties: list[_PlyProperty] = field(default_factory=list)


def _ply_header_lines(path: Path, data: bytes) -> tuple[list[str], int]:
    """The header lines (stripped, 'ply' to before 'end_header') and the byte offset of the body."""
    if not data.startswith(b"ply"):
        raise DatasetError(path, "not a PLY file (it does not start with 'ply')")
    lines: list[str] = []
    start = 0
    while (newline := data.find(b"\n", start)) >= 0:
        try:
            line = data[start:newline].decode("ascii").strip()
        except UnicodeDecodeError:
            raise DatasetError(path, f"PLY header line {len(lines) + 1} is not ASCII text") from None
        start = newline + 1
        if line == "end_header":
            return lines, start
        lines.append(line)
    raise DatasetError(path, "truncated PLY header: no 'end_header' line")


def _ply_type(path: Path, number: int, name: str) -> str:
    if name not in PLY_SCALAR_TYPES:
        raise DatasetError(path, f"PLY header line {number}: unknown property type '{name}'")
    return PLY_SCALAR_TYPES[name]


def _ply_property(path: Path, number: int, parts: list[str]) -> _PlyProperty:
    """`property TYPE NAME` or `property list COUNT_TYPE TYPE NAME`."""
    if len(parts) == 5 and parts[1] == "list":
        return _PlyProperty(parts[4], _ply_type(path, number, parts[3]), _ply_type(path, number, parts[2]))
    if len(parts) == 3:
        return _PlyProperty(parts[2], _ply_type(path, number, parts[1]), None)
    raise DatasetError(path, f"PLY header line {number}: malformed property line {' '.join(parts)!r}")


def _ply_header(path: Path, data: bytes) -> tuple[str, list[_PlyElement], int]:
    """(format, elements in file order, byte offset of the body) of a PLY file."""
    lines, offset = _ply_header_lines(path, data)
    if lines[0] != "ply":
        raise DatasetError(path, "not a PLY file (its first line is not 'ply')")
    ply_format, elements = None, []
    for number, line in enumerate(lines[1:], start=2):
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format" and len(parts) == 3:
            if parts[1] not in PLY_FORMATS:
                raise DatasetError(path, f"unsupported PLY format '{parts[1]}' (readable: {', '.join(PLY_FORMATS)})")
            ply_format = parts[1]
        elif parts[0] == "element" and len(parts) == 3 and parts[2].isdigit():
            elements.append(_PlyElement(parts[1], int(parts[2])))
        elif parts[0] == "property" and elements:
            prop = _ply_property(path, number, parts)
            if prop.name in {p.name for p in elements[-1].properties}:
                raise DatasetError(path, f"PLY header line {number}: property '{prop.name}' given twice")
            elements[-1].properties.append(prop)
        else:
            raise DatasetError(path, f"PLY header line {number}: unexpected line {line!r}")
    if ply_format is None:
        raise DatasetError(path, "PLY header has no 'format' line")
    return ply_format, elements, offset


def _check_mesh_elements(path: Path, elements: list[_PlyElement]) -> None:
    """A vertex element of scalar properties with x, y, z; a non-empty face element of one index list."""
    by_name = {e.name: e for e in elements}
    vertex, face = by_name.get("vertex"), by_name.get("face")
    if vertex is None or not {"x", "y", "z"} <= {p.name for p in vertex.properties}:
        raise DatasetError(path, "PLY file has no vertex element with x, y and z properties")
    if any(p.count_type is not None for p in vertex.properties):
        raise DatasetError(path, "unsupported PLY file: the vertex element has a list property")
    if face is None or face.count == 0:
        raise DatasetError(path, "PLY file has no faces (a point cloud, not a mesh)")
    prop = face.properties[0] if len(face.properties) == 1 else None
    if prop is None or prop.name not in PLY_FACE_LISTS or prop.count_type is None or prop.value_type[0] not in "iu":
        raise DatasetError(
            path, f"unsupported PLY face element: expected one list of integers named {' or '.join(PLY_FACE_LISTS)}"
        )


def _ascii_vertices(path: Path, rows: list[list[str]], element: _PlyElement) -> np.ndarray:
    """Vertices (N, 3) float64 from the ASCII rows of the vertex element (any extra columns ignored)."""
    names = [p.name for p in element.properties]
    short = next((i for i, row in enumerate(rows) if len(row) != len(names)), None)
    if short is not None:
        raise DatasetError(path, f"vertex {short} has {len(rows[short])} values, the header declares {len(names)}")
    try:
        values = np.array(rows, dtype=np.float64).reshape(len(rows), len(names))
    except ValueError:
        raise DatasetError(path, "a vertex value is not a number") from None
    return values[:, [names.index("x"), names.index("y"), names.index("z")]]


def _ascii_polygons(path: Path, rows: list[list[str]]) -> tuple[np.ndarray, np.ndarray]:
    """(vertex count per face (F,), all faces' vertex indices concatenated) from ASCII `n i1 ... in` rows."""
    counts, indices = [], []
    for number, row in enumerate(rows):
        try:
            values = [int(v) for v in row]
        except ValueError:
            raise DatasetError(path, f"face {number} is not a list of integers: {' '.join(row)!r}") from None
        if values[0] != len(values) - 1:
            raise DatasetError(path, f"face {number} declares {values[0]} vertices and lists {len(values) - 1}")
        counts.append(values[0])
        indices += values[1:]
    return np.array(counts, dtype=np.int64), np.array(indices, dtype=np.int64)


def _ascii_body(path: Path, data: bytes, offset: int, elements: list[_PlyElement]) -> _PlyBody:
    """The vertices and faces of an ASCII PLY body, one line per record."""
    try:
        rows = [line.split() for line in data[offset:].decode("ascii").splitlines() if line.strip()]
    except UnicodeDecodeError:
        raise DatasetError(path, "the body of an ASCII PLY file is not ASCII text") from None
    start = 0
    for element in elements:  # _check_mesh_elements made sure that there is a vertex and a face element
        chunk = rows[start : start + element.count]
        if len(chunk) < element.count:
            raise DatasetError(
                path, f"truncated PLY file: {element.count} {element.name} lines declared, {len(chunk)} found"
            )
        if element.name == "vertex":
            vertices = _ascii_vertices(path, chunk, element)
        elif element.name == "face":
            counts, indices = _ascii_polygons(path, chunk)
        start += element.count
    return vertices, counts, indices


def _require_bytes(path: Path, data: bytes, offset: int, size: int, what: str) -> None:
    if offset + size > len(data):
        raise DatasetError(
            path, f"truncated PLY file: {what} needs {size} bytes at offset {offset}, the file has {len(data)}"
        )


def _binary_records(path: Path, data: bytes, offset: int, element: _PlyElement) -> tuple[np.ndarray, int]:
    """The records (structured array) of an element of scalar properties and the offset after them."""
    if any(p.count_type is not None for p in element.properties):
        raise DatasetError(path, f"unsupported binary PLY element '{element.name}': it has a list property")
    dtype = np.dtype([(p.name, "<" + p.value_type) for p in element.properties])
    _require_bytes(path, data, offset, element.count * dtype.itemsize, f"{element.name} data ({element.count} records)")
    return np.frombuffer(data, dtype, element.count, offset), offset + element.count * dtype.itemsize


def _uniform_binary_polygons(
    data: bytes, offset: int, count: int, count_type: np.dtype, index_type: np.dtype
) -> tuple[np.ndarray, np.ndarray, int] | None:
    """`_binary_polygons` in one read when all `count` faces have the first face's vertex count, else None."""
    if offset + count_type.itemsize > len(data):
        return None
    n = int(np.frombuffer(data, count_type, 1, offset)[0])
    dtype = np.dtype([("n", count_type), ("indices", index_type, (n,))])
    if offset + count * dtype.itemsize > len(data):
        return None
    records = np.frombuffer(data, dtype, count, offset)
    if not (records["n"] == n).all():
        return None
    indices = records["indices"].reshape(-1).astype(np.int64)
    return np.full(count, n, dtype=np.int64), indices, offset + count * dtype.itemsize


def _binary_polygons(path: Path, data: bytes, offset: int, element: _PlyElement) -> tuple[np.ndarray, np.ndarray, int]:
    """(vertex count per face (F,), concatenated face indices, offset after the faces) of a binary face element."""
    prop = element.properties[0]
    count_type, index_type = np.dtype("<" + prop.count_type), np.dtype("<" + prop.value_type)
    uniform = _uniform_binary_polygons(data, offset, element.count, count_type, index_type)
    if uniform is not None:
        return uniform
    counts, indices = np.empty(element.count, dtype=np.int64), []
    for number in range(element.count):
        _require_bytes(path, data, offset, count_type.itemsize, f"face {number}")
        n = counts[number] = int(np.frombuffer(data, count_type, 1, offset)[0])
        offset += count_type.itemsize
        _require_bytes(path, data, offset, n * index_type.itemsize, f"face {number}")
        indices.append(np.frombuffer(data, index_type, n, offset))
        offset += n * index_type.itemsize
    return counts, np.concatenate(indices).astype(np.int64), offset


def _binary_body(path: Path, data: bytes, offset: int, elements: list[_PlyElement]) -> _PlyBody:
    """The vertices and faces of a binary little-endian PLY body."""
    for element in elements:  # _check_mesh_elements made sure that there is a vertex and a face element
        if element.name == "face":
            counts, indices, offset = _binary_polygons(path, data, offset, element)
        else:
            records, offset = _binary_records(path, data, offset, element)
            if element.name == "vertex":
                vertices = np.column_stack([records[a] for a in "xyz"]).astype(np.float64)
    return vertices, counts, indices


def _fan_triangles(path: Path, counts: np.ndarray, indices: np.ndarray, n_vertices: int) -> np.ndarray:
    """Triangles (M, 3) of polygons given as vertex counts (F,) and concatenated indices, each polygon
    `i0 i1 ... ik` fanned from its first vertex into `(i0, i1, i2), (i0, i2, i3), ...`, in file order."""
    if (counts < 3).any():
        face = int(np.argmax(counts < 3))
        raise DatasetError(path, f"face {face} has {counts[face]} vertices, a polygon needs at least 3")
    bad = (indices < 0) | (indices >= n_vertices)
    if bad.any():
        raise DatasetError(path, f"face index {indices[bad][0]} out of range for {n_vertices} vertices")
    per_face = counts - 2
    starts = np.repeat(np.cumsum(counts) - counts, per_face)  # of each triangle's polygon in `indices`
    k = np.arange(per_face.sum()) - np.repeat(np.cumsum(per_face) - per_face, per_face) + 1
    return np.stack([indices[starts], indices[starts + k], indices[starts + k + 1]], axis=1)


def read_ply(path: Path) -> TriangleMesh:
    """The triangle mesh of a PLY file, `ascii` or `binary_little_endian`.

    Vertices (N, 3) float64 come from the vertex element's x, y, z (other vertex
    properties, e.g. normals or colours, are skipped); faces are the face element's
    `vertex_indices` lists, polygons of more than 3 vertices fan-triangulated (M, 3) int64.
    Other elements are skipped (in a binary file only those of scalar properties).
    Raises DatasetError naming the file when it cannot be read, is not PLY, has another
    format, is truncated, has no faces, or a face index is out of range.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DatasetError(path, f"cannot be read ({exc.strerror})") from None
    ply_format, elements, offset = _ply_header(path, data)
    _check_mesh_elements(path, elements)
    body = _ascii_body if ply_format == "ascii" else _binary_body
    vertices, counts, indices = body(path, data, offset, elements)
    return TriangleMesh(vertices, _fan_triangles(path, counts, indices, len(vertices)))


# ---------------------------------------------------------------- point to surface

SURFACE_TIE_M = 1e-9  # triangles this much farther than the closest one count as equally close (metres)


def _ratio(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    """numerator / denominator (M,) as a column (M, 1), 0 where the denominator is 0."""
    safe = np.where(denominator != 0, denominator, 1.0)
    return np.where(denominator != 0, numerator / safe, 0.0)[:, None]


def closest_points_on_triangles(point_m: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The closest point (M, 3) to `point_m` (3,) on each triangle (a[i], b[i], c[i]), corners (M, 3) in metres.

    Ericson, Real-Time Collision Detection, 5.1.5: the Voronoi region of the triangle
    (vertex, edge or face) that holds the point decides the closest point. A zero-area
    triangle gives a point on it, not necessarily its closest one.
    """
    ab, ac, ap, bp, cp = b - a, c - a, point_m - a, point_m - b, point_m - c
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2

    regions = [
        (d1 <= 0) & (d2 <= 0),  # vertex a
        (d3 >= 0) & (d4 <= d3),  # vertex b
        (vc <= 0) & (d1 >= 0) & (d3 <= 0),  # edge ab
        (d6 >= 0) & (d5 <= d6),  # vertex c
        (vb <= 0) & (d2 >= 0) & (d6 <= 0),  # edge ac
        (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),  # edge bc
    ]
    points = [
        a,
        b,
        a + _ratio(d1, d1 - d3) * ab,
        c,
        a + _ratio(d2, d2 - d6) * ac,
        b + _ratio(d4 - d3, (d4 - d3) + (d5 - d6)) * (c - b),
    ]
    total = va + vb + vc
    inside = a + _ratio(vb, total) * ab + _ratio(vc, total) * ac  # the face region
    return np.select([r[:, None] for r in regions], points, inside)


def surface_error(
    mesh: TriangleMesh, object_to_camera: Pose, point_cam_m: np.ndarray, normal_cam: np.ndarray
) -> tuple[float, float]:
    """(distance in metres, normal angle in degrees) of a camera-frame point to the mesh posed in the camera frame.

    The distance is from `point_cam_m` (3,) in metres to the closest point of the surface
    of `mesh` (object frame) moved by `object_to_camera`. The angle, in [0, 180], is the one
    between `normal_cam` (3,), a unit vector (any non-zero length gives the same angle),
    and the outward normal of the closest triangle (outward: the corners run
    counter-clockwise seen from outside, as `brick_mesh` builds them); an opposite normal
    gives 180. Where several triangles are equally close (within SURFACE_TIE_M, e.g. at an
    edge), the angle is the smallest of theirs. Zero-area triangles are left out.
    """
    point, normal = np.asarray(point_cam_m, dtype=np.float64), np.asarray(normal_cam, dtype=np.float64)
    if point.shape != (3,) or normal.shape != (3,) or not np.linalg.norm(normal) > 0:
        raise ValueError(
            f"expected a point (3,) and a non-zero normal (3,), got shapes {point.shape} and {normal.shape}"
        )
    corners = object_to_camera.apply(mesh.vertices)[mesh.faces]  # (M, 3, 3)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    kept = np.linalg.norm(normals, axis=1) > 0
    if not kept.any():
        raise ValueError("the mesh has no triangle of non-zero area")
    corners, normals = corners[kept], normals[kept]
    distances = np.linalg.norm(closest_points_on_triangles(point, *corners.transpose(1, 0, 2)) - point, axis=1)
    closest = distances <= distances.min() + SURFACE_TIE_M
    sines, cosines = np.linalg.norm(np.cross(normals[closest], normal), axis=1), normals[closest] @ normal
    angles = np.degrees(np.arctan2(sines, cosines))
    return float(distances.min()), float(angles.min())
