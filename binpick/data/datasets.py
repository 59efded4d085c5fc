"""Opening the configured dataset, whatever its format (the `dataset` config group)."""

import numpy as np

from binpick.core.config import DatasetConfig
from binpick.data.capture import CaptureDataset
from binpick.data.sileane import SileaneDataset

LOADERS = {"sileane": SileaneDataset, "capture": CaptureDataset}  # one per binpick.core.config.DATASET_FORMATS


def open_dataset(cfg: DatasetConfig) -> SileaneDataset | CaptureDataset:
    """The dataset at `cfg.root` read with the loader of `cfg.format`.

    Both loaders offer `frame_ids`, `len()`, iteration over `Frame`s and `load(frame_id)`.
    (`cfg.format` is one of them: the schema checks it.)
    """
    return LOADERS[cfg.format](cfg.root)


def spread_frame_ids(frame_ids: list[str], n: int) -> list[str]:
    """At most `n` of `frame_ids`, evenly spaced over the list, first and last included."""
    if not frame_ids or n < 1:
        return []
    picks = np.unique(np.linspace(0, len(frame_ids) - 1, min(n, len(frame_ids))).round().astype(int))
    return [frame_ids[i] for i in picks]
