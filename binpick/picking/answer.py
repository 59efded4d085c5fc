"""A pick answer as JSON (schema `binpick.pick/1`) and as an overlay image.

JSON, one object:
- `schema`: "binpick.pick/1"; `frame`: `{"id", "width", "height"}` (pixels);
- `status`: "pick" or "nothing_to_pick"; `reason`: why nothing (null on "pick");
- `chosen_rank`: the rank of the pick to execute, the best-ranked candidate with a pose (null: none);
- `counts`: `{"proposals", "candidates"}`;
- `picks`: the ranked candidates, best first, each
  `{"rank", "mask_id", "mask": COCO RLE {"size": [H, W], "counts"}, "bbox_xywh" (pixels),
  "score" (lower is better), "terms": {name: {"value", "weighted"}}, "pose", "no_pose_reason"}`,
  where `pose` is null (then `no_pose_reason` says why) or
  `{"contact_px": [u, v], "camera": {"point_m", "normal", "approach"}, "world": same or null,
  "flatness_mm", "disc_radius_px", "plane_points", "inliers"}`;
- `units`: what the numbers are in; `configuration`: weights, proposer, pre-filter, area mode,
  pick settings; `timings_s`: wall seconds per step (`load`, `proposals`, `features`,
  `score`, `pose`, `total`); `versions`: of the project and the libraries that decide the answer.

Camera frame: x right, y down, z forward (the optical axis), metres. World frame: the
source's camera pose (Siléane `camera_params.txt`; captures `extrinsics.json`), absent
otherwise. `normal` points from the surface towards the camera; `approach` = -normal is
the direction the gripper moves.
"""

import platform
from importlib.metadata import version

import cv2
import numpy as np

from binpick.core.frame import Frame, Intrinsics
from binpick.core.rle import encode_mask
from binpick.picking.picker import Pick, PickAnswer
from binpick.picking.pose import PickPose

SCHEMA = "binpick.pick/1"
UNITS = {
    "point_m": "metres",
    "normal, approach": "unit vectors",
    "flatness_mm": "millimetres",
    "contact_px, bbox_xywh, disc_radius_px": "pixels (u right, v down)",
    "timings_s": "seconds",
    "camera": "camera frame: x right, y down, z forward",
    "world": "the source's world frame (camera pose)",
}
LIBRARIES = ("numpy", "opencv-python-headless", "pycocotools", "pandas")
APPROACH_ARROW_M = 0.04  # the approach arrow of the overlay starts this far out along the normal


def _vector(v: np.ndarray | None) -> list[float] | None:
    return None if v is None else [float(x) for x in v]


def pose_json(pose: PickPose) -> dict:
    world = (
        None
        if pose.point_world_m is None
        else {
            "point_m": _vector(pose.point_world_m),
            "normal": _vector(pose.normal_world),
            "approach": _vector(pose.approach_world),
        }
    )
    return {
        "contact_px": list(pose.contact_px),
        "camera": {
            "point_m": _vector(pose.point_m),
            "normal": _vector(pose.normal),
            "approach": _vector(pose.approach),
        },
        "world": world,
        "flatness_mm": pose.flatness_mm,
        "disc_radius_px": pose.disc_radius_px,
        "plane_points": pose.plane_points,
        "inliers": pose.inliers,
    }


def pick_json(p: Pick) -> dict:
    return {
        "rank": p.rank,
        "mask_id": p.mask_id,
        "mask": encode_mask(p.mask),
        "bbox_xywh": p.bbox_xywh,
        "score": p.score,
        "terms": {n: {"value": p.terms[n], "weighted": p.weighted[n]} for n in p.terms},
        "pose": None if p.pose is None else pose_json(p.pose),
        "no_pose_reason": p.no_pose_reason,
    }


def answer_json(answer: PickAnswer) -> dict:
    """The JSON object of an answer (module docstring)."""
    h, w = answer.image_size
    chosen = answer.chosen
    return {
        "schema": SCHEMA,
        "frame": {"id": answer.frame_id, "width": w, "height": h},
        "status": "pick" if chosen else "nothing_to_pick",
        "reason": answer.reason,
        "chosen_rank": chosen.rank if chosen else None,
        "counts": {"proposals": answer.proposals, "candidates": answer.candidates},
        "picks": [pick_json(p) for p in answer.picks],
        "units": UNITS,
        "configuration": answer.configuration,
        "timings_s": answer.timings_s,
        "versions": {
            "binpick": version("binpick"),
            "python": platform.python_version(),
            **{name: version(name) for name in LIBRARIES},
        },
    }


def _project(intrinsics: Intrinsics, point_m: np.ndarray) -> tuple[int, int]:
    u, v = intrinsics.project(point_m[None, :])[0]
    return int(round(u)), int(round(v))


def overlay_image(frame: Frame, answer: PickAnswer) -> np.ndarray:
    """(H, W, 3) uint8 RGB: the frame dimmed, the other candidates outlined thin, the chosen
    mask filled and outlined, its contact point and the approach arrow (from 4 cm out along
    the normal onto the contact point), and a caption."""
    image = (frame.rgb.astype(np.float32) * 0.55).astype(np.uint8)
    chosen = answer.chosen
    for p in answer.picks:
        if p is not chosen:
            contours, _ = cv2.findContours(p.mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(image, contours, -1, (200, 200, 200), 1, cv2.LINE_AA)
    if chosen is None:
        cv2.putText(image, answer.reason[:80], (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        return image
    colour = np.array([86, 180, 233], dtype=np.float32)  # Okabe-Ito sky blue
    image[chosen.mask] = (0.55 * image[chosen.mask] + 0.45 * colour).astype(np.uint8)
    contours, _ = cv2.findContours(chosen.mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(image, contours, -1, tuple(int(c) for c in colour), 2, cv2.LINE_AA)
    pose = chosen.pose
    contact = tuple(pose.contact_px)
    start = _project(frame.intrinsics, pose.point_m + APPROACH_ARROW_M * pose.normal)
    cv2.arrowedLine(image, start, contact, (230, 159, 0), 2, cv2.LINE_AA, tipLength=0.25)  # Okabe-Ito orange
    cv2.circle(image, contact, 5, (255, 255, 255), -1, cv2.LINE_AA)
    cv2.circle(image, contact, 5, (0, 0, 0), 1, cv2.LINE_AA)
    x, y, z = pose.point_m
    caption = (
        f"rank {chosen.rank}  score {chosen.score:.2f}  point ({x:.3f}, {y:.3f}, {z:.3f}) m  "
        f"flatness {pose.flatness_mm:.2f} mm"
    )
    cv2.putText(image, caption, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return image
