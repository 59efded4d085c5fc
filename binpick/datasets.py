"""Opening the configured dataset, whatever its format (the `dataset` config group)."""

from binpick.capture import CaptureDataset
from binpick.config import DatasetConfig
from binpick.sileane import SileaneDataset

LOADERS = {"sileane": SileaneDataset, "capture": CaptureDataset}


def open_dataset(cfg: DatasetConfig) -> SileaneDataset | CaptureDataset:
    """The dataset at `cfg.root` read with the loader of `cfg.format`.

    Both loaders offer `frame_ids`, `len()`, iteration over `Frame`s and `load(frame_id)`.
    """
    if cfg.format not in LOADERS:
        raise ValueError(f"dataset '{cfg.name}': unknown format '{cfg.format}', expected one of {sorted(LOADERS)}")
    return LOADERS[cfg.format](cfg.root)
