"""The SAM backends on a tiny random-weight SAM: schema, prompts from depth, one embedding per frame, errors."""

import inspect
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")  # the sam extra (make test installs it); without it the module is skipped
segment_anything = pytest.importorskip("segment_anything")
from segment_anything import SamAutomaticMaskGenerator, sam_model_registry  # noqa: E402

from binpick.core.config import SamConfig  # noqa: E402
from binpick.core.frame import Frame, Intrinsics  # noqa: E402
from binpick.proposals.records import decode_mask, validate_record  # noqa: E402
from binpick.proposals.sam import (  # noqa: E402
    SAM_CHECKPOINT_URL,
    SamAutomaticProposer,
    SamCheckpointError,
    SamPromptedProposer,
    depth_regions,
    load_sam,
)
from tests.conftest import composed  # noqa: E402
from tests.tiny_sam import build_tiny_sam  # noqa: E402

SAM = composed("proposals=sam").proposals  # conf/proposals/sam.yaml, checked
SAM_PROMPTED = composed("proposals=sam_prompted").proposals
H, W = 96, 128
FLOOR_M = 1.0  # depth of the floor at x = 0; it recedes 2.5 cm across the image
BOXES = {  # name -> (row_start, row_stop, col_start, col_stop, top depth in metres)
    "a": (10, 40, 12, 44, 0.90),
    "b": (52, 86, 56, 98, 0.85),
    "c": (14, 36, 90, 120, 0.95),
}
NO_THRESHOLDS = replace(SAM_PROMPTED.mask_filter, pred_iou_thresh=0.0, stability_score_thresh=0.0)
KEEP_ALL = replace(NO_THRESHOLDS, box_nms_thresh=1.0)  # no IoU exceeds 1: NMS keeps every mask
NOTHING_SURVIVES = replace(
    SAM_PROMPTED.mask_filter, pred_iou_thresh=1.01, stability_score_thresh=1.01
)  # stability <= 1
PROMPTS = replace(SAM_PROMPTED.prompts, min_region_area_px=50)


def scene_frame(rgb: np.ndarray | None = None, depth_m: np.ndarray | None = None) -> Frame:
    """A 96x128 RGB-D frame: a slightly tilted floor and three raised boxes (BOXES).

    The floor is noisy grey, each box a flat colour; a 3x3 hole of missing depth sits
    in the middle of box "b" and a 6x6 one on the floor.
    """
    rng = np.random.default_rng(0)
    if rgb is None:
        rgb = rng.integers(90, 110, (H, W, 3), dtype=np.uint8)
        for i, (r0, r1, c0, c1, _) in enumerate(BOXES.values()):
            rgb[r0:r1, c0:c1] = [(200, 40, 40), (40, 200, 40), (40, 40, 200)][i]
    if depth_m is None:
        depth_m = np.tile(FLOOR_M + 0.025 * np.arange(W, dtype=np.float32) / W, (H, 1))
        for r0, r1, c0, c1, top in BOXES.values():
            depth_m[r0:r1, c0:c1] = top
        depth_m[68:71, 76:79] = np.nan
        depth_m[88:94, 4:10] = np.nan
    return Frame(
        frame_id="scene",
        rgb=rgb,
        depth_m=depth_m.astype(np.float32),
        intrinsics=Intrinsics(W, H, 120.0, 120.0, W / 2 - 0.5, H / 2 - 0.5),
        instances=None,
    )


def box_iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two inclusive pixel boxes [x0, y0, x1, y1]."""
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]) + 1)
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]) + 1)
    area = lambda box: (box[2] - box[0] + 1) * (box[3] - box[1] + 1)  # noqa: E731
    return float(ix * iy / (area(a) + area(b) - ix * iy))


def assert_valid_records(records: list, frame: Frame, backend: str) -> None:
    for record in records:
        validate_record(record, frame.shape)
        assert record["backend"] == backend
        mask = decode_mask(record)
        assert mask.shape == frame.shape and mask.sum() == record["area"] > 0


@pytest.fixture(scope="module")
def tiny_sam():
    return build_tiny_sam(seed=0)


def count_calls(module: torch.nn.Module, calls: list[int], batch_size) -> torch.utils.hooks.RemovableHandle:
    """Append `batch_size(output)` of each forward call of `module` to `calls`."""
    return module.register_forward_hook(lambda _module, _args, output: calls.append(batch_size(output)))


# --- backend "sam" ---------------------------------------------------------------------


def test_sam_backend_gives_schema_valid_records(tiny_sam) -> None:
    frame = scene_frame()
    generator = replace(SAM.generator, points_per_side=8, pred_iou_thresh=0.0, stability_score_thresh=0.0)
    records = SamAutomaticProposer(tiny_sam, generator).propose(frame)
    assert records
    assert_valid_records(records, frame, "sam")
    assert all(record["crop_box"] == [0.0, 0.0, W, H] for record in records)


def test_sam_backend_with_unreachable_thresholds_gives_no_record(tiny_sam) -> None:
    generator = replace(SAM.generator, points_per_side=8, pred_iou_thresh=1.01, stability_score_thresh=1.01)
    assert SamAutomaticProposer(tiny_sam, generator).propose(scene_frame()) == []


# --- backend "sam_prompted" ------------------------------------------------------------


def test_prompted_backend_gives_records_with_one_embedding_and_few_prompts(tiny_sam) -> None:
    frame = scene_frame()
    encoder_calls: list[int] = []
    decoder_batches: list[int] = []
    handles = [
        count_calls(tiny_sam.image_encoder, encoder_calls, lambda embedding: embedding.shape[0]),
        count_calls(tiny_sam.mask_decoder, decoder_batches, lambda masks_and_iou: masks_and_iou[1].shape[0]),
    ]
    try:
        records = SamPromptedProposer(tiny_sam, PROMPTS, NO_THRESHOLDS, prompts_per_batch=4).propose(frame)
    finally:
        for handle in handles:
            handle.remove()
    assert records
    assert_valid_records(records, frame, "sam_prompted")
    assert all(record["crop_box"] == [0.0, 0.0, W, H] for record in records)
    assert encoder_calls == [1]
    n_prompts = sum(decoder_batches)
    assert n_prompts == 2 * len(depth_regions(frame.depth_m, PROMPTS))
    assert 6 <= n_prompts < 1024 / 20
    assert len(decoder_batches) > 2 and max(decoder_batches) <= 4  # batched, box and point batches apart


def test_prompted_backend_with_unreachable_thresholds_gives_no_record(tiny_sam) -> None:
    assert SamPromptedProposer(tiny_sam, PROMPTS, NOTHING_SURVIVES).propose(scene_frame()) == []


def test_prompted_record_points_are_the_prompts(tiny_sam) -> None:
    frame = scene_frame()
    regions = depth_regions(frame.depth_m, PROMPTS)
    anchors = {tuple(p) for p in regions.points_xy.tolist()}
    anchors |= {tuple(p) for p in ((regions.boxes_xyxy[:, :2] + regions.boxes_xyxy[:, 2:]) / 2).tolist()}
    records = SamPromptedProposer(tiny_sam, PROMPTS, KEEP_ALL).propose(frame)
    assert len(records) > len(regions)  # 3 masks per prompt, 2 prompts per region, empty masks dropped
    assert all(tuple(record["point_coords"][0]) in anchors for record in records)


def test_each_raised_box_gets_a_tight_box_prompt_and_an_inner_point() -> None:
    regions = depth_regions(scene_frame().depth_m, PROMPTS)
    for r0, r1, c0, c1, _ in BOXES.values():
        truth = np.array([c0, r0, c1 - 1, r1 - 1], dtype=np.float32)
        best = max(range(len(regions)), key=lambda i: box_iou(regions.boxes_xyxy[i], truth))
        assert np.array_equal(regions.boxes_xyxy[best], truth)  # the object in front keeps all its pixels
        x, y = regions.points_xy[best]
        assert c0 + 5 <= x < c1 - 5 and r0 + 5 <= y < r1 - 5  # far from the box's boundary


def test_regions_are_largest_first_and_capped() -> None:
    depth_m = scene_frame().depth_m
    regions = depth_regions(depth_m, PROMPTS)
    assert list(regions.areas) == sorted(regions.areas, reverse=True)
    assert len(regions) > 4  # floor, three boxes, and the floor's two depth slabs (2.5 cm > 2 cm)
    capped = depth_regions(depth_m, replace(PROMPTS, max_prompts=4))
    assert len(capped) == 2 and np.array_equal(capped.areas, regions.areas[:2])


def test_black_image_does_not_crash(tiny_sam) -> None:
    frame = scene_frame(rgb=np.zeros((H, W, 3), dtype=np.uint8))
    generator = replace(SAM.generator, points_per_side=4, pred_iou_thresh=0.0, stability_score_thresh=0.0)
    assert_valid_records(SamAutomaticProposer(tiny_sam, generator).propose(frame), frame, "sam")
    assert_valid_records(SamPromptedProposer(tiny_sam, PROMPTS, NO_THRESHOLDS).propose(frame), frame, "sam_prompted")


def test_frame_without_any_depth_gives_no_prompt_and_no_record(tiny_sam) -> None:
    frame = scene_frame(depth_m=np.full((H, W), np.nan, dtype=np.float32))
    assert len(depth_regions(frame.depth_m, PROMPTS)) == 0
    assert SamPromptedProposer(tiny_sam, PROMPTS, NO_THRESHOLDS).propose(frame) == []


# --- configuration ---------------------------------------------------------------------


def test_generator_config_covers_every_generator_parameter() -> None:
    parameters = inspect.signature(SamAutomaticMaskGenerator.__init__).parameters
    expected = {k: p.default for k, p in parameters.items() if k not in ("self", "model", "point_grids", "output_mode")}
    assert asdict(SAM.generator) == expected  # conf/proposals/sam.yaml: SAM's own defaults


# --- checkpoint errors -----------------------------------------------------------------


def assert_checkpoint_message(error: pytest.ExceptionInfo, *parts: str) -> None:
    message = str(error.value)
    for part in ("proposals.checkpoint", SAM_CHECKPOINT_URL, "sam_vit_b_01ec64.pth", *parts):
        assert part in message, f"{part!r} not in {message!r}"


@pytest.mark.parametrize("checkpoint", [None, ""])
def test_missing_checkpoint_value(checkpoint: str | None) -> None:
    with pytest.raises(SamCheckpointError) as error:
        load_sam("vit_b", checkpoint, "cpu")
    assert_checkpoint_message(error, "no checkpoint is set")


@pytest.mark.parametrize("config", [SAM, SAM_PROMPTED])
def test_missing_checkpoint_in_config(config) -> None:
    proposer = SamAutomaticProposer if isinstance(config, SamConfig) else SamPromptedProposer
    with pytest.raises(SamCheckpointError) as error:
        proposer.from_config(config)
    assert_checkpoint_message(error, "no checkpoint is set")


def test_nonexistent_checkpoint(tmp_path: Path) -> None:
    path = tmp_path / "sam_vit_b.pth"
    with pytest.raises(SamCheckpointError) as error:
        load_sam("vit_b", str(path), "cpu")
    assert_checkpoint_message(error, str(path), "does not exist")


def test_corrupt_checkpoint(tmp_path: Path) -> None:
    path = tmp_path / "corrupt.pth"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(SamCheckpointError) as error:
        load_sam("vit_b", str(path), "cpu")
    assert_checkpoint_message(error, str(path), "corrupt")


def test_checkpoint_of_another_model(tmp_path: Path, tiny_sam) -> None:
    path = tmp_path / "tiny.pth"
    torch.save(tiny_sam.state_dict(), path)
    with pytest.raises(SamCheckpointError) as error:
        load_sam("vit_b", str(path), "cpu")
    assert_checkpoint_message(error, str(path), "does not match model_type 'vit_b'", "embedding dim is 64")


def test_checkpoint_of_another_sam_size_names_its_model_type(tmp_path: Path) -> None:
    path = tmp_path / "large.pth"
    torch.save({"image_encoder.patch_embed.proj.weight": torch.zeros(1024, 3, 16, 16)}, path)
    with pytest.raises(SamCheckpointError) as error:
        load_sam("vit_b", str(path), "cpu")
    assert_checkpoint_message(error, str(path), "seems to be a 'vit_l' checkpoint", "proposals.model_type=vit_l")


def test_unknown_model_type(tmp_path: Path) -> None:
    path = tmp_path / "sam.pth"
    with pytest.raises(SamCheckpointError) as error:
        load_sam("vit_x", str(path), "cpu")
    assert_checkpoint_message(
        error, str(path), "unknown model_type 'vit_x'", "proposals.model_type", "'vit_b'", "'vit_h'", "'vit_l'"
    )


def test_matching_checkpoint_loads_through_from_config(tmp_path: Path, tiny_sam, monkeypatch) -> None:
    """The success path, with the tiny SAM registered as a model type: weights come back bit for bit."""
    path = tmp_path / "tiny.pth"
    torch.save(tiny_sam.state_dict(), path)
    monkeypatch.setitem(sam_model_registry, "tiny", lambda checkpoint=None: build_tiny_sam(seed=1))
    proposer = SamPromptedProposer.from_config(
        replace(SAM_PROMPTED, model_type="tiny", checkpoint=str(path), device="cpu")
    )
    loaded = proposer.predictor.model.state_dict()
    assert all(torch.equal(value, loaded[key]) for key, value in tiny_sam.state_dict().items())
    assert not proposer.predictor.model.training
