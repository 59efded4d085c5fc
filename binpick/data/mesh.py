"""Triangle meshes and rigid poses, with ASCII PLY input/output (the Siléane `mesh.ply`)."""

from dataclasses import dataclass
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


def read_ply(path: Path) -> TriangleMesh:
    """Read an ASCII PLY mesh (x y z first vertex properties; faces triangulated as fans)."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, "file not found")
    lines = path.read_text().splitlines()
    if not lines or lines[0].strip() != "ply" or not any(l.startswith("format ascii") for l in lines[:3]):
        raise DatasetError(path, "not an ASCII PLY file")
    counts: dict[str, int] = {}
    try:
        end = next(i for i, line in enumerate(lines) if line.strip() == "end_header")
        for line in lines[:end]:
            parts = line.split()
            if parts[0] == "element":
                counts[parts[1]] = int(parts[2])
        n_vertices, n_faces = counts["vertex"], counts.get("face", 0)
        body = lines[end + 1 :]
        vertices = np.array([[float(v) for v in l.split()[:3]] for l in body[:n_vertices]])
        faces = []
        for line in body[n_vertices : n_vertices + n_faces]:
            idx = [int(v) for v in line.split()]
            faces += [(idx[1], idx[k], idx[k + 1]) for k in range(2, idx[0])]
    except (StopIteration, KeyError, ValueError, IndexError) as exc:
        raise DatasetError(path, f"malformed PLY ({exc!r})") from exc
    return TriangleMesh(vertices.reshape(-1, 3), np.array(faces, dtype=np.int64).reshape(-1, 3))
