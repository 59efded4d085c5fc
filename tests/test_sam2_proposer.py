"""The SAM 2 backend on a tiny random-weight SAM 2: the SAM backend's records, the generator's
settings, checkpoint and package errors, the masks stage with its cache, and Hydra's global state."""

import inspect
import json
import sys
from dataclasses import asdict, replace
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")  # the sam extra (make test installs it); without it the module is skipped
pytest.importorskip("sam2")
from sam2.automatic_mask_generator import SAM2AutomaticMaskGenerator  # noqa: E402

from binpick.core.config import EXECUTOR_SCHEMAS, ConfigValueError  # noqa: E402
from binpick.proposals.records import RECORD_KEYS  # noqa: E402
from binpick.proposals.runner import build_proposer, make_executor  # noqa: E402
from binpick.proposals.sam2 import SAM2_CHECKPOINT_URL, Sam2AutomaticProposer, Sam2CheckpointError, load_sam2  # noqa: E402
from tests.conftest import composed, stage  # noqa: E402
from tests.test_sam_proposers import H, W, assert_valid_records, scene_frame  # noqa: E402
from tests.tiny_sam2 import (  # noqa: E402
    TINY_SAM2_CONFIG,
    TINY_SAM2_OVERRIDES,
    build_tiny_sam2,
    write_official_checkpoint,
)

SAM2 = composed("proposals=sam2").proposals  # conf/proposals/sam2.yaml, checked
EVERY_MASK = replace(  # a few prompts; no threshold, no NMS: every non-empty mask of the random model
    SAM2.generator, points_per_side=2, pred_iou_thresh=0.0, stability_score_thresh=0.0, box_nms_thresh=1.0
)
TINY_OVERRIDES = [  # proposals= overrides selecting the tiny SAM 2 with EVERY_MASK's generator
    "proposals=sam2",
    "proposals.device=cpu",
    "proposals.hydra_overrides_extra=[" + ",".join(f"'{o}'" for o in TINY_SAM2_OVERRIDES) + "]",
    "proposals.generator.points_per_side=2",
    "proposals.generator.pred_iou_thresh=0",
    "proposals.generator.stability_score_thresh=0",
    "proposals.generator.box_nms_thresh=1",
]


@pytest.fixture(scope="module")
def tiny_sam2():
    return build_tiny_sam2(seed=0)


@pytest.fixture
def tiny_checkpoint(tmp_path: Path, tiny_sam2) -> Path:
    return write_official_checkpoint(tiny_sam2, tmp_path / "tiny_sam2.pt")


def test_sam2_backend_gives_the_sam_backend_s_records(tiny_sam2) -> None:
    frame = scene_frame()
    records = Sam2AutomaticProposer(tiny_sam2, EVERY_MASK).propose(frame)
    assert len(records) > 4  # 4 prompts, 3 masks each, empty ones dropped
    assert_valid_records(records, frame, "sam2")
    assert all(tuple(record) == RECORD_KEYS for record in records)
    assert all(record["crop_box"] == [0.0, 0.0, W, H] and len(record["point_coords"]) == 1 for record in records)


def test_sam2_backend_with_unreachable_thresholds_gives_no_record(tiny_sam2) -> None:
    generator = replace(EVERY_MASK, pred_iou_thresh=1.01, stability_score_thresh=1.01)
    assert Sam2AutomaticProposer(tiny_sam2, generator).propose(scene_frame()) == []


def test_generator_config_covers_every_generator_parameter() -> None:
    parameters = inspect.signature(SAM2AutomaticMaskGenerator.__init__).parameters
    skipped = ("self", "model", "point_grids", "output_mode", "kwargs")
    expected = {k: p.default for k, p in parameters.items() if k not in skipped}
    assert asdict(SAM2.generator) == expected  # conf/proposals/sam2.yaml: SAM 2's own defaults


def test_matching_checkpoint_loads_through_the_config_and_hydra_composes_after(tiny_checkpoint, tiny_sam2) -> None:
    """The official format's weights come back bit for bit; the project composes conf/ after sam2
    was imported and built (its global Hydra state set aside), and sam2 builds after that."""
    config = replace(SAM2, checkpoint=str(tiny_checkpoint), hydra_overrides_extra=TINY_SAM2_OVERRIDES, device="cpu")
    proposer = Sam2AutomaticProposer.from_config(config)
    loaded = proposer.generator.predictor.model.state_dict()
    assert all(torch.equal(value, loaded[key]) for key, value in tiny_sam2.state_dict().items())
    assert not proposer.generator.predictor.model.training
    assert composed("proposals=sam2", "proposals.generator.points_per_side=3").proposals.generator.points_per_side == 3
    assert load_sam2(TINY_SAM2_CONFIG, str(tiny_checkpoint), TINY_SAM2_OVERRIDES, "cpu") is not None


# --- checkpoint and package errors -----------------------------------------------------


def load_error(checkpoint: Path | None, model_cfg: str = TINY_SAM2_CONFIG, overrides=TINY_SAM2_OVERRIDES) -> str:
    """The one-line message of loading `checkpoint`, checked to name the key and the official files."""
    with pytest.raises(Sam2CheckpointError) as error:
        load_sam2(model_cfg, None if checkpoint is None else str(checkpoint), overrides, "cpu")
    message = str(error.value)
    assert "\n" not in message
    for part in ("proposals.checkpoint", "proposals.model_cfg", SAM2_CHECKPOINT_URL, "sam2.1_hiera_tiny.pt"):
        assert part in message, f"{part!r} not in {message!r}"
    return message


def test_missing_checkpoint(tmp_path: Path) -> None:
    assert "no checkpoint is set" in load_error(None)
    with pytest.raises(Sam2CheckpointError, match="no checkpoint is set"):
        build_proposer(SAM2)  # conf/proposals/sam2.yaml as shipped
    message = load_error(tmp_path / "sam2.1_hiera_tiny.pt")
    assert str(tmp_path / "sam2.1_hiera_tiny.pt") in message and "does not exist" in message


def test_corrupt_checkpoint(tmp_path: Path) -> None:
    path = tmp_path / "corrupt.pt"
    path.write_bytes(bytes(range(256)) * 16)
    assert "corrupt" in load_error(path)


def test_a_sam_checkpoint_is_not_a_sam2_one(tmp_path: Path, tiny_sam2) -> None:
    path = tmp_path / "state_dict.pt"
    torch.save(tiny_sam2.state_dict(), path)  # a state dict at the top, as SAM's files hold it
    assert 'no "model" state dict' in load_error(path)


def test_checkpoint_of_another_model(tiny_checkpoint) -> None:
    message = load_error(tiny_checkpoint, overrides=[])  # the tiny weights for the real Hiera-tiny
    assert "does not match model_cfg 'configs/sam2.1/sam2.1_hiera_t.yaml'" in message


@pytest.mark.parametrize(
    ("model_cfg", "overrides"),
    [("configs/sam2.1/sam2.1_hiera_x.yaml", []), (TINY_SAM2_CONFIG, ["model.image_encoder.no_such_key=1"])],
)
def test_a_model_config_the_package_cannot_compose(tiny_checkpoint, model_cfg: str, overrides: list[str]) -> None:
    assert "cannot be composed from the sam2 package's configs" in load_error(tiny_checkpoint, model_cfg, overrides)


def test_the_backend_without_sam2_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "sam2", None)  # importing it fails as if it were not installed
    for executor in sorted(EXECUTOR_SCHEMAS):
        with pytest.raises(ConfigValueError) as error:
            make_executor(composed(f"executor={executor}").executor, SAM2)
        message = str(error.value)
        assert message.startswith("config value proposals.backend=sam2: needs the optional dependencies")
        assert "SAM2_BUILD_CUDA=0 pip install --no-build-isolation sam2==1.1.0" in message and "\n" not in message


# --- the masks stage and its cache -----------------------------------------------------


def masks_stage(work: Path, dataset: Path, checkpoint: Path) -> dict:
    """The masks stage by hand on the tiny SAM 2; its run log."""
    overrides = ["dataset=sileane", f"dataset.root={dataset}", *TINY_OVERRIDES, f"proposals.checkpoint={checkpoint}"]
    result = stage("masks", *overrides, cwd=work)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    return json.loads((work / "logs/masks/sileane/sam2.json").read_text())


@pytest.mark.stage
def test_the_masks_stage_caches_sam2_proposals_and_a_new_checkpoint_invalidates_them(
    tiny_sileane: Path, tmp_path: Path, tiny_sam2
) -> None:
    frames = ["brick_0_000", "brick_0_001"]
    checkpoint = write_official_checkpoint(tiny_sam2, tmp_path / "tiny.pt")
    assert masks_stage(tmp_path, tiny_sileane, checkpoint)["computed"] == frames
    cache = tmp_path / "data/proposals/sileane/sam2"
    first = {p.name: p.read_bytes() for p in sorted(cache.glob("*.json"))}
    assert all(json.loads(data)["records"] for data in first.values())
    assert masks_stage(tmp_path, tiny_sileane, checkpoint)["reused"] == frames
    write_official_checkpoint(build_tiny_sam2(seed=1), checkpoint)  # another model at the same path
    rerun = masks_stage(tmp_path, tiny_sileane, checkpoint)
    assert rerun["outdated"] == frames and rerun["computed"] == frames
    assert {p.name: p.read_bytes() for p in sorted(cache.glob("*.json"))} != first
