"""A look at a dataset: a montage of frames (rgb | depth | segmentation) and a summary."""

from collections.abc import Iterable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from binpick.core.evaluation import PICKABLE_VISIBLE_FRACTION
from binpick.core.frame import Frame


def instance_id_image(frame: Frame) -> np.ndarray:
    """(H, W) int instance ids (0 = background) from the frame's instance masks."""
    ids = np.zeros(frame.shape, dtype=np.int32)
    for instance in frame.instances or ():
        ids[instance.mask] = instance.instance_id
    return ids


def preview_figure(frames: list[Frame], title: str) -> plt.Figure:
    """One row per frame: RGB, depth in metres (missing depth in black), ground-truth instances."""
    fig, axes = plt.subplots(len(frames), 3, figsize=(12, 3.2 * len(frames)), squeeze=False)
    depth_cmap = matplotlib.colormaps["viridis"].with_extremes(bad="black")
    for row, frame in zip(axes, frames):
        row[0].imshow(frame.rgb)
        row[0].set_title(f"{frame.frame_id}: RGB")
        image = row[1].imshow(np.ma.masked_invalid(frame.depth_m), cmap=depth_cmap)
        missing = np.isnan(frame.depth_m).mean()
        row[1].set_title(f"depth (m), missing {missing:.1%} in black")
        fig.colorbar(image, ax=row[1], fraction=0.035)
        if frame.instances is None:
            row[2].text(0.5, 0.5, "no ground-truth\nsegmentation", ha="center", va="center", transform=row[2].transAxes)
        else:
            ids = np.ma.masked_equal(instance_id_image(frame), 0)
            row[2].imshow(frame.rgb // 3)
            row[2].imshow(ids % 20, cmap="tab20", vmin=0, vmax=19, interpolation="nearest")
            row[2].set_title(f"segmentation: {len(frame.instances)} instances")
        for ax in row:
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def dataset_summary(frames: Iterable[Frame]) -> dict:
    """Counts over a dataset: frames, image size, missing depth, instances and visible fractions.

    `instances_visible_at_least_95_percent` counts the instances of known visible fraction
    at least PICKABLE_VISIBLE_FRACTION visible (None when no instance's fraction is known).
    """
    sizes, missing, n_instances, visible = set(), [], [], []  # visible: the known visible fractions
    n_frames = n_with_gt = 0
    for frame in frames:
        n_frames += 1
        sizes.add(f"{frame.shape[1]}x{frame.shape[0]}")
        missing.append(float(np.isnan(frame.depth_m).mean()))
        if frame.instances is not None:
            n_with_gt += 1
            n_instances.append(len(frame.instances))
            visible += [i.visible_fraction for i in frame.instances if i.visible_fraction is not None]
    return {
        "frames": n_frames,
        "frames_with_ground_truth": n_with_gt,
        "image_sizes": sorted(sizes),
        "missing_depth_fraction_mean": float(np.mean(missing)) if missing else None,
        "instances_per_frame_mean": float(np.mean(n_instances)) if n_instances else None,
        "instances_per_frame_min": int(min(n_instances)) if n_instances else None,
        "instances_per_frame_max": int(max(n_instances)) if n_instances else None,
        "instances_visible_at_least_95_percent": int(np.sum(np.array(visible) >= PICKABLE_VISIBLE_FRACTION))
        if visible
        else None,
        "instances_total": int(np.sum(n_instances)) if n_instances else 0,
    }
