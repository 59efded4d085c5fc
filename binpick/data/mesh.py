"""Triangle meshes and rigid poses, with ASCII PLY output (the Siléane `mesh.ply`)."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np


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
