"""Proposals per frame and single-frame pick latency on every cell-shift setting, beside the home setting's.

For each setting of conf/cell_shift/default.yaml (binpick/shift/cells.py), scenes 0 .. SCENES - 1
are rendered as the benchmark renders them and answered by `Picker` (built once, `final`
weights, the default proposer, top-5 poses, as a cell runs it) on the frame without its ground
truth (as a cell's frames come). Each frame is picked PASSES times and its time is the median
over the passes (a shared machine's single pass swings by a third). Prints, per setting, the
median proposals per frame and median pick seconds per frame, each as a ratio to the home
setting's (goal: within 2x), and the pixels per frame (the 1 s goal holds for 640x480 frames).
Run from the project root:

    python benchmarks/cell_shift_latency.py
"""

import dataclasses
import os
import time

import numpy as np
from arguments import benchmark_arguments  # benchmarks/arguments.py, beside this script

from binpick.core.compose import compose_conf, to_config
from binpick.picking.picker import Picker, pick_config
from binpick.report.tables import HOME_SETTING
from binpick.shift.cells import setting_synth
from binpick.synth.generator import build_scene, render_scene, scene_frame

SCENES, PASSES = 4, 3
GOAL_RATIO, GOAL_VGA_S = 2.0, 1.0


def setting_frames(config, overrides: dict) -> list:
    """The setting's first SCENES frames, without ground truth."""
    synth = setting_synth(config.synth, overrides, config.cell_shift)
    frames = []
    for index in range(SCENES):
        live = build_scene(synth, index)
        try:
            frame = scene_frame(live, render_scene(live, live.rng)[0], live.name)
        finally:
            live.close()
        frames.append(dataclasses.replace(frame, instances=None, depth_gt_m=None))
    return frames


def main() -> None:
    benchmark_arguments(__doc__)
    config = to_config(compose_conf())
    picker = Picker(pick_config("final", "geometric"), "final")
    picker(setting_frames(config, {})[0])  # one-time costs (thread pools, lazily loaded code), not counted
    rows = {}
    for name, overrides in config.cell_shift.settings.items():
        frames = setting_frames(config, overrides)
        seconds = np.zeros((PASSES, len(frames)))
        proposals = []
        for k in range(PASSES):
            for i, frame in enumerate(frames):
                start = time.perf_counter()
                answer = picker(frame)
                seconds[k, i] = time.perf_counter() - start
                if k == 0:
                    proposals.append(answer.proposals)
        rows[name] = (float(np.median(proposals)), float(np.median(np.median(seconds, axis=0))), frames[0].shape)
    home_proposals, home_s, _ = rows[HOME_SETTING]
    print(f"{os.cpu_count()} CPUs; median over {SCENES} scenes of each frame's median over {PASSES} passes")
    print(f"{'setting':24s} {'pixels':>9s} {'proposals':>9s} {'x home':>6s} {'pick s':>7s} {'x home':>6s}")
    for name, (count, seconds, (h, w)) in rows.items():
        flags = [m for m, ratio in (("proposals", count / home_proposals), ("pick", seconds / home_s)) if ratio > 2]
        flags += ["over 1 s at 640x480"] if (h, w) == (480, 640) and seconds > GOAL_VGA_S else []
        print(
            f"{name:24s} {w:>4d}x{h:<4d} {count:9.0f} {count / home_proposals:6.2f} {seconds:7.3f} "
            f"{seconds / home_s:6.2f}  {'MISSED: ' + ', '.join(flags) if flags else ''}"
        )


if __name__ == "__main__":
    main()
