"""Depth-map helpers shared by the proposers and the features."""

import cv2
import numpy as np

INPAINT_RADIUS_PX = 3


def inpaint_missing_depth(depth_m: np.ndarray) -> np.ndarray:
    """Depth (H, W) metres with missing (NaN or <= 0) pixels filled by Navier-Stokes inpainting.

    As in the thesis: `cv2.inpaint(depth_mm_uint16, invalid_u8, 3, cv2.INPAINT_NS)` on a
    millimetre copy, back to metres; valid pixels keep their exact value. A map with no
    valid pixel is returned as all NaN (there is nothing to fill from).
    """
    depth = np.asarray(depth_m, dtype=np.float32)
    invalid = ~np.isfinite(depth) | (depth <= 0)
    if not invalid.any():
        return depth.copy()
    if invalid.all():
        return np.full(depth.shape, np.nan, dtype=np.float32)
    depth_mm = np.where(invalid, 0, np.clip(np.rint(depth * 1000), 0, 65535)).astype(np.uint16)
    filled_mm = cv2.inpaint(depth_mm, invalid.astype(np.uint8), INPAINT_RADIUS_PX, cv2.INPAINT_NS)
    return np.where(invalid, filled_mm.astype(np.float32) / 1000, depth).astype(np.float32)
