"""A frame as the files a pick request sends (and the pick command reads as loose files): the
capture format's colour PNG, uint16 depth PNG in millimetres and intrinsics.json
(binpick/data/capture.py), as bytes keyed by the request's part names."""

import json

import cv2
import numpy as np

from binpick.core.frame import Frame

DEPTH_UNIT_M = 0.001  # millimetre depth codes; NaN (no depth) is written as 0


def frame_files(frame: Frame) -> dict[str, bytes]:
    """`color`, `depth` and `intrinsics` of `frame` (its lens taken as pinhole, as Frame's are)."""
    k = frame.intrinsics
    intrinsics = {"width": k.width, "height": k.height, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy}
    depth_codes = np.nan_to_num(frame.depth_m / DEPTH_UNIT_M).round().astype(np.uint16)
    return {
        "color": cv2.imencode(".png", cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))[1].tobytes(),
        "depth": cv2.imencode(".png", depth_codes)[1].tobytes(),
        "intrinsics": json.dumps(intrinsics | {"depth_scale": DEPTH_UNIT_M}).encode(),
    }
