"""Opening the configured dataset, whatever its format (the `dataset` config group)."""

from pathlib import Path

import numpy as np

from binpick.core.config import DatasetConfig
from binpick.core.errors import DatasetError
from binpick.data.bop import SCENE_CAMERA_FILE, SCENE_FOLDER, BopDataset, scene_file
from binpick.data.capture import INTRINSICS_FILE, CaptureDataset
from binpick.data.checks import require_folder
from binpick.data.sileane import CAMERA_PARAMS_FILE, SileaneDataset

LOADERS = {
    "sileane": SileaneDataset,
    "capture": CaptureDataset,
    "bop": BopDataset,
}  # one per binpick.core.config.DATASET_FORMATS
Dataset = SileaneDataset | CaptureDataset | BopDataset


def open_dataset(cfg: DatasetConfig) -> Dataset:
    """The dataset at `cfg.root` read with the loader of `cfg.format` (a BOP split: its `cfg.scenes`).

    Every loader offers `frame_ids`, `len()`, iteration over `Frame`s and `load(frame_id)`.
    (`cfg.format` is one of them, and `cfg.scenes` empty and `cfg.masks_on_depth_only` false
    for the others: the schema checks it.)
    """
    if cfg.format == "bop":
        return BopDataset(cfg.root, cfg.scenes, cfg.models)
    if cfg.format == "capture":
        return CaptureDataset(cfg.root, cfg.masks_on_depth_only)
    return LOADERS[cfg.format](cfg.root)


def is_bop_split(root: Path) -> bool:
    """Whether `root` holds a BOP scene folder (a 6-digit name with a scene_camera.json, or .json.gz)."""
    return any(
        p.is_dir() and SCENE_FOLDER.fullmatch(p.name) and scene_file(p, SCENE_CAMERA_FILE) is not None
        for p in root.iterdir()
    )


def open_dataset_folder(root: str | Path) -> Dataset:
    """A dataset folder read with the loader its files call for: `camera_params.txt` (Siléane),
    `intrinsics.json` (capture) or scene folders with `scene_camera.json` (a BOP split, every scene)."""
    root = Path(root)
    require_folder(root)
    for marker, fmt in ((CAMERA_PARAMS_FILE, "sileane"), (INTRINSICS_FILE, "capture")):
        if (root / marker).is_file():
            return LOADERS[fmt](root)
    if is_bop_split(root):
        return BopDataset(root)
    raise DatasetError(
        root,
        f"not a dataset folder: neither {CAMERA_PARAMS_FILE} (Siléane) nor {INTRINSICS_FILE} "
        f"(capture) is in it, nor a scene folder with {SCENE_CAMERA_FILE} (a BOP split)",
    )


def spread_frame_ids(frame_ids: list[str], n: int) -> list[str]:
    """At most `n` of `frame_ids`, evenly spaced over the list, first and last included."""
    if not frame_ids or n < 1:
        return []
    picks = np.unique(np.linspace(0, len(frame_ids) - 1, min(n, len(frame_ids))).round().astype(int))
    return [frame_ids[i] for i in picks]
