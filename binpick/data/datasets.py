"""Opening the configured dataset, whatever its format (the `dataset` config group)."""

from pathlib import Path

import numpy as np

from binpick.core.config import DatasetConfig
from binpick.core.errors import DatasetError
from binpick.data.capture import INTRINSICS_FILE, CaptureDataset
from binpick.data.sileane import CAMERA_PARAMS_FILE, SileaneDataset

LOADERS = {"sileane": SileaneDataset, "capture": CaptureDataset}  # one per binpick.core.config.DATASET_FORMATS


def open_dataset(cfg: DatasetConfig) -> SileaneDataset | CaptureDataset:
    """The dataset at `cfg.root` read with the loader of `cfg.format`.

    Both loaders offer `frame_ids`, `len()`, iteration over `Frame`s and `load(frame_id)`.
    (`cfg.format` is one of them: the schema checks it.)
    """
    return LOADERS[cfg.format](cfg.root)


def open_dataset_folder(root: str | Path) -> SileaneDataset | CaptureDataset:
    """A dataset folder read with the loader its files call for: `camera_params.txt` (Siléane)
    or `intrinsics.json` (capture)."""
    root = Path(root)
    for marker, fmt in ((CAMERA_PARAMS_FILE, "sileane"), (INTRINSICS_FILE, "capture")):
        if (root / marker).is_file():
            return LOADERS[fmt](root)
    raise DatasetError(root, f"not a dataset folder: neither {CAMERA_PARAMS_FILE} (Siléane) nor {INTRINSICS_FILE} "
                             f"(capture) is in it")


def spread_frame_ids(frame_ids: list[str], n: int) -> list[str]:
    """At most `n` of `frame_ids`, evenly spaced over the list, first and last included."""
    if not frame_ids or n < 1:
        return []
    picks = np.unique(np.linspace(0, len(frame_ids) - 1, min(n, len(frame_ids))).round().astype(int))
    return [frame_ids[i] for i in picks]
