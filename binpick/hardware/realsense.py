"""Capture RGB-D frames from an Intel RealSense camera into the capture folder layout.

As in the thesis (D435i): colour BGR8 and depth z16 at 640x480 and 30 Hz, depth aligned
to colour with `rs.align`, 30 warm-up frames for auto-exposure, PNGs with depth in
the sensor's units (millimetres on a D435i; `depth_scale` records metres per unit) and
the intrinsics of the aligned stream, its lens distortion included: `model` is
librealsense's name of the distortion model (`brown_conrady`, `inverse_brown_conrady`, ...)
and `coeffs` its 5 coefficients (k1, k2, p1, p2, k3 for Brown-Conrady), which the capture
loader undoes (binpick/data/capture.py, "Lens distortion"). Read the result with
`dataset=capture dataset.root=OUT`.

    python -m binpick.hardware.realsense --out data/captures --frames 20

Needs the optional extra (`.venv/bin/pip install -e '.[realsense]'`) and a connected camera.
"""

import argparse
import logging
from pathlib import Path

import numpy as np
from tqdm import tqdm

from binpick.core.frame import Intrinsics
from binpick.data.capture import INTRINSICS_FILE, CaptureIntrinsics, write_intrinsics_json
from binpick.data.images import write_png

logger = logging.getLogger(__name__)

WIDTH, HEIGHT, FPS = 640, 480, 30
WARMUP_FRAMES = 30


def import_pyrealsense2():
    """The pyrealsense2 module, or a RuntimeError that says how to install it."""
    try:
        import pyrealsense2 as rs
    except ImportError:
        raise RuntimeError(
            "pyrealsense2 is not installed: RealSense capture needs the optional extra "
            "(`.venv/bin/pip install -e '.[realsense]'`, which brings Intel's librealsense)."
        ) from None
    return rs


def capture(out_dir: Path, n_frames: int, interval_frames: int = 1) -> None:
    """Save `n_frames` aligned colour/depth pairs, one every `interval_frames` camera frames."""
    rs = import_pyrealsense2()
    if len(rs.context().query_devices()) == 0:
        raise RuntimeError(
            "no RealSense camera found: connect one (USB 3) and check it appears in `rs-enumerate-devices`"
        )
    pipeline, config = rs.pipeline(), rs.config()
    config.enable_stream(rs.stream.color, WIDTH, HEIGHT, rs.format.bgr8, FPS)
    config.enable_stream(rs.stream.depth, WIDTH, HEIGHT, rs.format.z16, FPS)
    profile = pipeline.start(config)
    try:
        depth_scale = profile.get_device().first_depth_sensor().get_depth_scale()
        align = rs.align(rs.stream.color)
        for _ in range(WARMUP_FRAMES):
            pipeline.wait_for_frames()
        out_dir = Path(out_dir)
        intrinsics_written = False
        for index in tqdm(range(n_frames), desc="capture", unit="frame"):
            for _ in range(interval_frames):
                frames = align.process(pipeline.wait_for_frames())
            color, depth = frames.get_color_frame(), frames.get_depth_frame()
            if not intrinsics_written:
                i = color.profile.as_video_stream_profile().get_intrinsics()
                intrinsics = Intrinsics(i.width, i.height, i.fx, i.fy, i.ppx, i.ppy)
                model = str(i.model).rsplit(".", 1)[-1]  # rs.distortion.brown_conrady -> brown_conrady
                out_dir.mkdir(parents=True, exist_ok=True)
                write_intrinsics_json(
                    out_dir / INTRINSICS_FILE,
                    CaptureIntrinsics(intrinsics, depth_scale, model, tuple(float(c) for c in i.coeffs)),
                )
                intrinsics_written = True
            name = f"frame_{index:04d}"
            bgr = np.asanyarray(color.get_data())
            write_png(out_dir / "color" / f"{name}.png", bgr[:, :, ::-1])  # write_png takes RGB
            write_png(out_dir / "depth" / f"{name}.png", np.asanyarray(depth.get_data()).astype(np.uint16))
    finally:
        pipeline.stop()
    logger.info("saved %d frames to %s (depth scale %.6f m/unit)", n_frames, out_dir, depth_scale)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="capture folder to write")
    parser.add_argument("--frames", type=int, default=20, help="number of frames to save")
    parser.add_argument("--interval", type=int, default=15, help="camera frames between saved frames")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO)
    try:
        capture(args.out, args.frames, args.interval)
    except RuntimeError as exc:
        parser.exit(2, f"error: {exc}\n")


if __name__ == "__main__":
    main()
