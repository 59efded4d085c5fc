"""The one frame type that every stage consumes, whatever the data source."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the colour/depth image, in pixels."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def backproject(self, u: np.ndarray, v: np.ndarray, z_m: np.ndarray) -> np.ndarray:
        """Camera-frame points (N, 3) in metres from pixel coordinates and depth.

        The camera frame is x right, y down, z forward: `x = z/fx*(u-cx)`, `y = z/fy*(v-cy)`.
        """
        z = np.asarray(z_m, dtype=np.float64)
        x = z / self.fx * (np.asarray(u, dtype=np.float64) - self.cx)
        y = z / self.fy * (np.asarray(v, dtype=np.float64) - self.cy)
        return np.stack([x, y, z], axis=-1)

    def project(self, points_cam_m: np.ndarray) -> np.ndarray:
        """Pixel coordinates (N, 2) as (u, v) of camera-frame points (N, 3) in metres."""
        p = np.asarray(points_cam_m, dtype=np.float64)
        u = self.fx * p[:, 0] / p[:, 2] + self.cx
        v = self.fy * p[:, 1] / p[:, 2] + self.cy
        return np.stack([u, v], axis=-1)


@dataclass(frozen=True)
class Instance:
    """One ground-truth object instance of a frame."""

    instance_id: int
    mask: np.ndarray  # (H, W) bool, the visible pixels of the instance
    visible_fraction: float | None  # visible share of the full silhouette in [0, 1]; None when unknown


@dataclass(frozen=True)
class Frame:
    """One RGB-D frame with optional ground truth.

    Depth is in metres along the optical axis (z), float32, with NaN where the sensor
    gave no depth. `instances` is None when the source has no ground-truth segmentation
    (an empty tuple means ground truth exists and the frame has no object).
    `camera_to_world` is the camera pose as a (4, 4) float64 homogeneous rigid transform,
    `p_world = camera_to_world @ [p_cam, 1]`, mapping camera-frame points in metres (x right,
    y down, z forward, as `Intrinsics.backproject` gives them) to the world frame; None
    when the source gives no camera pose. `ground_truth_defined` marks the pixels that the
    ground truth labels at all (object or background): a source annotated on its point
    clouds, such as the OSD captures, labels only pixels with measured depth, and the metrics
    ignore the others (a void region); None: every pixel is labelled.
    """

    frame_id: str
    rgb: np.ndarray  # (H, W, 3) uint8, RGB order
    depth_m: np.ndarray  # (H, W) float32 metres, NaN = no depth
    intrinsics: Intrinsics
    instances: tuple[Instance, ...] | None
    depth_gt_m: np.ndarray | None = None  # (H, W) float32 metres, ideal depth when the source has it
    camera_to_world: np.ndarray | None = None  # (4, 4) float64, camera frame -> world frame (metres)
    scene_id: str | None = None  # the scene (one pile, several views) where the source groups frames; None: its own
    ground_truth_defined: np.ndarray | None = (
        None  # (H, W) bool, where the ground truth labels pixels; None: everywhere
    )

    @property
    def scene(self) -> str:
        """The frame's scene: `scene_id`, else the frame itself (tuning splits frames by scene)."""
        return self.frame_id if self.scene_id is None else self.scene_id

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) in pixels."""
        return self.depth_m.shape  # type: ignore[return-value]

    @property
    def has_ground_truth(self) -> bool:
        return self.instances is not None
