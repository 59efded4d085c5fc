"""Seconds per frame of each SAM backend's automatic mask generator on one 640x480 frame.

SAM ViT-B (`segment_anything`'s `sam_model_registry["vit_b"]()`, backend `sam`) and SAM 2.1
Hiera-tiny and Hiera-base-plus (the sam2 package's configs/sam2.1/sam2.1_hiera_t.yaml and
_b+.yaml, backend `sam2`), each the full-size architecture with random weights (the speed
does not depend on the values), on the GPU when torch sees one, else on the CPU with torch on
every core. Each generator runs at its own defaults (points_per_side 32) and at the project's
settings (conf/proposals/sam.yaml, sam2.yaml) where they differ (today they do not: one row
each). The random model's masks mostly fail the generators' thresholds, so the figures hold
the model's work for every prompt but little of the encoding of kept masks (a trained
model keeps tens to a hundred or so per frame). The frame is the dataset's first
(default: data/synthetic_bricks, written by `make repro`). Each measurement is one warm-up
call at 1 point per side (model and kernels loaded) then the median of --repeats timed calls
(default 1: ViT-B at 32 x 32 takes minutes on a 2-core CPU). Prints per row the backend and
model, points per side (prompts), device and threads, seconds per frame, masks.

    python benchmarks/sam_speed.py [DATASET_ROOT] [--repeats N]
"""

import inspect
import os
import platform
import re
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, fields, replace
from pathlib import Path

import torch
from arguments import PROJECT, benchmark_arguments  # benchmarks/arguments.py, beside this script
from sam2.automatic_mask_generator import SAM2AutomaticMaskGenerator
from segment_anything import SamAutomaticMaskGenerator, sam_model_registry

from binpick.core.compose import compose_conf, to_config
from binpick.core.config import SamGeneratorConfig
from binpick.data.sileane import SileaneDataset
from binpick.proposals.sam2 import build_random_sam2
from binpick.proposals.sam_shared import resolve_device

SAM2_MODELS = {
    "Hiera-tiny": "configs/sam2.1/sam2.1_hiera_t.yaml",
    "Hiera-base-plus": "configs/sam2.1/sam2.1_hiera_b+.yaml",
}


def settings(generator: type, project: SamGeneratorConfig) -> dict[str, SamGeneratorConfig]:
    """The generator class's constructor defaults and the project's settings (`project`, of the
    same config class), one entry when they are the same."""
    parameters = inspect.signature(generator.__init__).parameters
    default = type(project)(**{f.name: parameters[f.name].default for f in fields(project)})
    return {"default = project": project} if default == project else {"default": default, "project": project}


def cpu_name() -> str:
    """The CPU's model name (/proc/cpuinfo), else the machine's architecture."""
    cpuinfo = Path("/proc/cpuinfo")
    names = re.findall(r"^model name\s*:\s*(.+)$", cpuinfo.read_text(), re.M) if cpuinfo.is_file() else []
    return names[0] if names else platform.machine()


def timed(generate: Callable, rgb, repeats: int) -> tuple[float, int]:
    """Median seconds of `repeats` calls of generate(rgb), and the masks of the last."""
    seconds, masks = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        masks = generate(rgb)
        if torch.cuda.is_available():
            torch.cuda.synchronize()
        seconds.append(time.perf_counter() - start)
    return statistics.median(seconds), len(masks)


def measure(name: str, model: torch.nn.Module, generator: type, project: SamGeneratorConfig, rgb, repeats: int):
    for setting, cfg in settings(generator, project).items():
        generator(model, **asdict(replace(cfg, points_per_side=1)), output_mode="coco_rle").generate(rgb)  # warm-up
        amg = generator(model, **asdict(cfg), output_mode="coco_rle")
        seconds, masks = timed(amg.generate, rgb, repeats)
        points = cfg.points_per_side
        print(
            f"{name:26s} {setting:18s} points_per_side {points} ({points**2} prompts): "
            f"{seconds:7.1f} s per frame, {masks} masks",
            flush=True,
        )


def main() -> None:
    arguments = benchmark_arguments(__doc__, dataset_root=True, repeats=True)
    frame = SileaneDataset(arguments.root).load(SileaneDataset(arguments.root).frame_ids[0])
    device = resolve_device("auto")
    torch.set_num_threads(os.cpu_count() or 1)
    where = torch.cuda.get_device_name() if device == "cuda" else f"{cpu_name()}, {os.cpu_count()} cores, no GPU"
    print(
        f"{arguments.root} frame {frame.frame_id} {frame.shape[1]}x{frame.shape[0]}; {where}, "
        f"torch {torch.__version__} on {torch.get_num_threads()} threads; median of {arguments.repeats} run(s)"
    )
    conf = PROJECT / "conf"
    sam = to_config(compose_conf(["proposals=sam"], conf_dir=conf)).proposals
    sam2 = to_config(compose_conf(["proposals=sam2"], conf_dir=conf)).proposals
    with torch.no_grad():
        model = sam_model_registry["vit_b"]().to(device).eval()
        measure("sam ViT-B", model, SamAutomaticMaskGenerator, sam.generator, frame.rgb, arguments.repeats)
        for name, model_cfg in SAM2_MODELS.items():
            model = build_random_sam2(model_cfg, [], device)
            measure(f"sam2 2.1 {name}", model, SAM2AutomaticMaskGenerator, sam2.generator, frame.rgb, arguments.repeats)


if __name__ == "__main__":
    main()
