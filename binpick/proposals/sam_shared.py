"""What the SAM and SAM 2 backends share: the device, reading a checkpoint file, and the records of an
automatic mask generator.

Free of `segment_anything` and `sam2`: each backend needs only its own package.
"""

import pickle
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

import torch

from binpick.proposals.records import MaskRecord


def resolve_device(device: str) -> str:
    """`device`, with "auto" meaning "cuda" when torch sees a GPU, else "cpu"."""
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return device


def brief(error: BaseException, limit: int = 300) -> str:
    """The error's message on one line, cut to `limit` characters."""
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= limit else text[:limit] + "..."


def configured_path(checkpoint: str | None) -> str:
    """The checkpoint as an error message names it: its absolute path, or "unset"."""
    return "unset" if checkpoint in (None, "") else repr(str(Path(checkpoint).expanduser().absolute()))


def read_checkpoint(checkpoint: str | None, fail: Callable[[str], Exception]) -> Mapping:
    """The mapping that the local file `checkpoint` holds (torch.load with weights_only=True, on the CPU).

    Raises `fail(problem)`, `problem` in words, when no checkpoint is set, there is no such
    file, or the file is unreadable, corrupt or holds no mapping.
    """
    if checkpoint in (None, ""):
        raise fail("no checkpoint is set")
    path = Path(checkpoint).expanduser()
    if not path.is_file():
        raise fail("the file does not exist" if not path.exists() else "the path is not a file")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError) as error:
        raise fail(
            f"the file cannot be read as a PyTorch state dict, it is corrupt or not a checkpoint ({brief(error)})"
        ) from error
    if not isinstance(state, Mapping):
        raise fail(f"the file holds a {type(state).__name__}, not a state dict")
    return state


def generator_records(annotations: Iterable[dict], backend: str) -> list[MaskRecord]:
    """The records of an automatic mask generator's annotations (`SamAutomaticMaskGenerator` or
    `SAM2AutomaticMaskGenerator` with output_mode="coco_rle": the same keys); masks of the image's size (H, W).

    `predicted_iou` and `stability_score` are the model's own. Masks with no pixel are dropped:
    the generators keep them when stability_score_thresh is 0 (their stability is then 0, or
    NaN when even the low cutoff leaves no pixel: 0/0).
    """
    return [
        MaskRecord(
            segmentation=ann["segmentation"],
            area=int(ann["area"]),
            bbox=[float(v) for v in ann["bbox"]],
            predicted_iou=float(ann["predicted_iou"]),
            stability_score=float(ann["stability_score"]),
            point_coords=[[float(x), float(y)] for x, y in ann["point_coords"]],
            crop_box=[float(v) for v in ann["crop_box"]],
            backend=backend,
        )
        for ann in annotations
        if ann["area"] > 0
    ]
