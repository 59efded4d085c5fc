"""The configuration schema: one dataclass per config group of `conf/`, and the whole pipeline's.

The values live in one place, the YAML files of `conf/` (so that DVC sees every one of
them in `params.yaml`); these dataclasses hold no defaults, only types, units and ranges.
`binpick.core.compose` merges a composed config onto them: an unknown key, a missing
value or a value of the wrong type is rejected by OmegaConf naming the key, and a value
out of range by the dataclass's `__post_init__`, naming the key and the range.
"""

import math
import re
from dataclasses import dataclass, fields
from typing import Any

from omegaconf import MISSING

from binpick.core.paths import TUNED, WITHOUT_PREFILTER

SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")  # dataset and configuration names become folder names
AREA_MODES = ("range", "upper_limit", "gt_relative")
DATASET_FORMATS = ("sileane", "capture", "bop")  # the loaders of binpick.data.datasets
SYNTH_FORMATS = ("sileane", "bop")  # what the synthetic generator writes (binpick.synth.generator)
DEPTH_SENSORS = (  # the generator's depth sensor models (binpick.synth.generator.noisy_depth)
    "gaussian",  # noise a + b z^2, depth lost on steps and in random blobs
    "kinect",  # and a structured-light projector's shadow band beside each depth step
    "realsense",  # and dropout on dark, shiny and oblique surfaces, `dropout_share` of the pixels in all
)


class ConfigValueError(ValueError):
    """A configuration value is out of its range; the message names the key."""


def require(ok: bool, key: str, problem: str) -> None:
    if not ok:
        raise ConfigValueError(f"config value {key}: {problem}")


MAX_NAME_LENGTH = 100  # characters of a safe name: it names folders and files (most file systems allow 255 bytes)


def require_safe_name(value: str, key: str) -> None:
    require(
        bool(SAFE_NAME.fullmatch(value)) and ".." not in value,
        key,
        f"{value!r} is not a safe name (letters, digits, '_', '-', '.'; it names output folders)",
    )
    require(
        len(value) <= MAX_NAME_LENGTH,
        key,
        f"a name of {len(value)} characters is too long (at most {MAX_NAME_LENGTH}: it names output folders and files)",
    )


def require_positive(values: dict[str, float], group: str) -> None:
    for name, value in values.items():
        require(math.isfinite(value) and value > 0, f"{group}.{name}", f"must be finite and > 0, got {value}")


def require_fraction(value: float, key: str, low_open: bool = False) -> None:
    ok = math.isfinite(value) and (0 < value if low_open else 0 <= value) and value <= 1
    require(ok, key, f"must be in {'(' if low_open else '['}0, 1], got {value}")


@dataclass
class DatasetConfig:
    """Which frames to read: `format` picks the loader, `root` the folder, `scenes` the BOP scenes."""

    name: str = MISSING  # the conf/dataset option; names the output folders
    format: str = MISSING  # "sileane", "capture" or "bop"
    root: str = MISSING  # dataset folder (BOP: a split folder), relative to the project root or absolute
    scenes: list[int] = MISSING  # BOP scene ids to read, [] = every scene of the split; [] for the other formats
    # Captures: the masks label only pixels with measured depth (annotated on point clouds, as
    # the OSD captures are), so elsewhere the ground truth is undefined and the metrics ignore
    # those pixels (`Frame.ground_truth_defined`); false for the other formats.
    masks_on_depth_only: bool = MISSING
    # The object models that the trial stages read, which DVC tracks for them: a BOP
    # split's `models/` folder beside it (`<root>/../models`); the other formats keep theirs in
    # the root (Siléane: `mesh.ply`; captures have none), so there it is the root.
    models: str = MISSING

    def __post_init__(self) -> None:
        require_safe_name(self.name, "dataset.name")
        require(
            self.format in DATASET_FORMATS,
            "dataset.format",
            f"must be one of {list(DATASET_FORMATS)}, got {self.format!r}",
        )
        require(
            self.format == "bop" or self.models == self.root,
            "dataset.models",
            f"only a BOP dataset keeps its models outside its root (format {self.format!r} needs dataset.root, "
            f"{self.root!r}), got {self.models!r}",
        )
        require(
            self.format == "bop" or not self.scenes,
            "dataset.scenes",
            f"only a BOP dataset has scenes (format {self.format!r} needs []), got {list(self.scenes)}",
        )
        require(
            self.format == "capture" or not self.masks_on_depth_only,
            "dataset.masks_on_depth_only",
            f"only a capture dataset's masks can label depth only (format {self.format!r} needs false)",
        )
        require(
            all(scene >= 0 for scene in self.scenes) and len(set(self.scenes)) == len(self.scenes),
            "dataset.scenes",
            f"must be distinct scene ids >= 0, got {list(self.scenes)}",
        )


@dataclass
class SynthConfig:
    """The synthetic bricks generator (conf/synth/default.yaml). World frame z up, metres."""

    out_dir: str = (
        MISSING  # the dataset folder it writes (dataset=synthetic_bricks reads it), relative to the project root
    )
    format: str = (
        MISSING  # "sileane" (what dataset=synthetic_bricks reads) or "bop" (a BOP dataset, see binpick/data/bop.py)
    )
    seed: int = MISSING
    n_scenes: int = MISSING
    width: int = MISSING  # image size, pixels
    height: int = MISSING
    focal_px: float = MISSING  # fx = fy; the principal point is the image centre
    camera_location_m: list[float] = MISSING  # world frame
    camera_tilt_deg: float = MISSING  # rotation of the down-looking camera about the world x axis
    clip_m: list[float] = MISSING  # depth PNG clip range (clip_start, clip_end); depth_gt is NaN outside
    min_bricks: int = MISSING  # bricks per scene, drawn uniformly in [min_bricks, max_bricks]
    max_bricks: int = MISSING
    brick_size_m: list[float] = MISSING  # x, y, z (holes along z)
    n_holes: int = MISSING  # through-holes in a row along the brick's x axis
    hole_radius_m: float = MISSING
    bin_inner_size_m: list[float] = MISSING  # x, y
    bin_wall_height_m: float = MISSING  # above the bin floor
    noise_sigma_m: float = MISSING  # depth noise standard deviation a + b z^2 (z in metres) ...
    noise_sigma_quadratic_per_m: float = MISSING  # ... with a = noise_sigma_m, b = this
    edge_jump_m: float = MISSING  # depth steps larger than this between neighbours lose depth
    dropout_blobs: int = MISSING  # at most this many random holes in the depth map per scene
    depth_sensor: str = MISSING  # one of DEPTH_SENSORS (binpick/synth/generator.py, noisy_depth)
    projector_baseline_m: float = MISSING  # depth_sensor=kinect: the camera-to-projector baseline along image x
    dropout_share: float = MISSING  # depth_sensor=realsense: the share of the image's pixels without depth, [0, 1)
    bin_hue_offset: list[float] = MISSING  # the bin's hue is the bricks' plus a value drawn in [low, high], turns
    light_scale: float = MISSING  # the light's ambient and diffuse coefficients, as drawn, times this

    def __post_init__(self) -> None:
        require_positive(
            {
                "n_scenes": self.n_scenes,
                "width": self.width,
                "height": self.height,
                "focal_px": self.focal_px,
                "hole_radius_m": self.hole_radius_m,
            },
            "synth",
        )
        require(
            1 <= self.min_bricks <= self.max_bricks,
            "synth.min_bricks",
            f"need 1 <= min_bricks <= max_bricks, got {self.min_bricks}, {self.max_bricks}",
        )
        require(
            len(self.clip_m) == 2 and 0 < self.clip_m[0] < self.clip_m[1],
            "synth.clip_m",
            f"need 0 < clip_start < clip_end, got {self.clip_m}",
        )
        require(
            self.format in SYNTH_FORMATS, "synth.format", f"must be one of {list(SYNTH_FORMATS)}, got {self.format!r}"
        )
        require(
            self.depth_sensor in DEPTH_SENSORS,
            "synth.depth_sensor",
            f"must be one of {list(DEPTH_SENSORS)}, got {self.depth_sensor!r}",
        )
        require(
            0.0 <= self.dropout_share < 1.0, "synth.dropout_share", f"need 0 <= share < 1, got {self.dropout_share}"
        )
        require(
            self.projector_baseline_m >= 0.0,
            "synth.projector_baseline_m",
            f"must be >= 0, got {self.projector_baseline_m}",
        )
        require(
            len(self.bin_hue_offset) == 2 and self.bin_hue_offset[0] <= self.bin_hue_offset[1],
            "synth.bin_hue_offset",
            f"need [low, high] with low <= high, got {self.bin_hue_offset}",
        )
        require_positive({"light_scale": self.light_scale}, "synth")


@dataclass
class GeometricConfig:
    """The weight-free RGB-D proposer (conf/proposals/geometric.yaml; binpick/proposals/geometric.py)."""

    backend: str = MISSING  # "geometric"
    depth_jump_m: float = MISSING  # depth step between neighbours that is a full discontinuity, metres
    depth_jump_span_px: int = MISSING  # widest pixel offset over which depth steps are measured
    depth_slope_px: int = MISSING  # baseline of the surface slopes beside a step that may explain it, pixels
    normal_smoothing_px: float = MISSING  # spatial sigma of the bilateral filter on depth, pixels
    normal_step_px: int = MISSING  # distance of the normals compared for creases, pixels
    crease_angle_deg: float = MISSING  # normal angle that is a full crease, degrees
    convex_crease_weight: float = MISSING  # weight of convex creases relative to concave ones
    color_edge_weight: float = MISSING  # weight of colour edges
    color_contrast: float = MISSING  # Sobel gradient (8-bit units) that is a full colour edge
    thresholds: list[float] = MISSING  # edge-strength levels of the region hierarchy, each in (0, 1)
    min_region_px: int = MISSING  # smallest region of the hierarchy (e.g. the floor seen through a hole), pixels
    min_area_fraction: float = MISSING  # smallest candidate, fraction of the image
    max_area_fraction: float = MISSING  # largest candidate, fraction of the image
    nms_iou: float = MISSING  # mask IoU above which the lower-quality of two candidates is dropped
    max_pixels: int = MISSING  # a frame of more pixels is proposed resampled to about this many (its cost)

    def __post_init__(self) -> None:
        require_positive(
            {
                "max_pixels": self.max_pixels,
                "depth_jump_m": self.depth_jump_m,
                "depth_jump_span_px": self.depth_jump_span_px,
                "depth_slope_px": self.depth_slope_px,
                "normal_smoothing_px": self.normal_smoothing_px,
                "normal_step_px": self.normal_step_px,
                "crease_angle_deg": self.crease_angle_deg,
                "color_contrast": self.color_contrast,
                "min_region_px": self.min_region_px,
            },
            "proposals",
        )
        require(
            len(self.thresholds) > 0 and all(0 < t < 1 for t in self.thresholds),
            "proposals.thresholds",
            f"need at least one level, each in (0, 1), got {list(self.thresholds)}",
        )
        require_fraction(self.nms_iou, "proposals.nms_iou", low_open=True)
        require_fraction(self.min_area_fraction, "proposals.min_area_fraction")
        require_fraction(self.max_area_fraction, "proposals.max_area_fraction", low_open=True)
        require(
            self.min_area_fraction < self.max_area_fraction,
            "proposals.min_area_fraction",
            f"must be below max_area_fraction ({self.max_area_fraction}), got {self.min_area_fraction}",
        )


@dataclass
class SamGeneratorConfig:
    """Every `SamAutomaticMaskGenerator` parameter but model/point_grids/output_mode (conf/proposals/sam.yaml)."""

    points_per_side: int = MISSING  # grid of points_per_side**2 point prompts
    points_per_batch: int = MISSING  # prompts decoded together (memory vs speed)
    pred_iou_thresh: float = MISSING  # keep masks with predicted_iou > this (0 disables)
    stability_score_thresh: float = MISSING  # keep masks with stability_score >= this (0 disables)
    stability_score_offset: float = MISSING  # logit offset of the stability score
    box_nms_thresh: float = MISSING  # box IoU above which duplicates are suppressed
    crop_n_layers: int = MISSING  # >0: run again on 2**i x 2**i crops per layer i
    crop_nms_thresh: float = MISSING  # box IoU of the NMS between crops
    crop_overlap_ratio: float = MISSING  # overlap of first-layer crops, share of the image side
    crop_n_points_downscale_factor: int = MISSING  # points_per_side divided by this**i in layer i
    min_mask_region_area: int = MISSING  # px; >0 removes islands/holes smaller than this

    def __post_init__(self) -> None:
        require_positive(
            {"points_per_side": self.points_per_side, "points_per_batch": self.points_per_batch}, "proposals.generator"
        )
        for key in ("box_nms_thresh", "crop_nms_thresh"):
            require_fraction(getattr(self, key), f"proposals.generator.{key}", low_open=True)


@dataclass
class DepthPromptConfig:
    """How `depth_regions` turns a depth map into prompt regions (conf/proposals/sam_prompted.yaml)."""

    depth_jump_rel: float = MISSING  # a nearer pixel within jump_window_px by more than this * depth is a jump
    jump_window_px: int = MISSING
    slab_thickness_m: float = MISSING  # metres; depth slabs a region is split into, from its nearest point
    min_region_area_px: int = MISSING  # px; smaller regions and slab clusters get no prompt
    max_prompts: int = MISSING  # per frame; each region gives 2 (box, point), the largest regions first

    def __post_init__(self) -> None:
        require_positive(
            {
                "depth_jump_rel": self.depth_jump_rel,
                "jump_window_px": self.jump_window_px,
                "slab_thickness_m": self.slab_thickness_m,
                "max_prompts": self.max_prompts,
            },
            "proposals.prompts",
        )


@dataclass
class MaskFilterConfig:
    """SAM's own mask filters, as `SamAutomaticMaskGenerator` applies them."""

    pred_iou_thresh: float = MISSING  # keep masks with predicted_iou > this (0 disables)
    stability_score_thresh: float = MISSING  # keep masks with stability_score >= this (0 disables)
    stability_score_offset: float = MISSING  # logit offset of the stability score
    box_nms_thresh: float = MISSING  # box IoU above which duplicates are suppressed

    def __post_init__(self) -> None:
        require_fraction(self.box_nms_thresh, "proposals.mask_filter.box_nms_thresh", low_open=True)


@dataclass
class SamConfig:
    """The `sam` backend (conf/proposals/sam.yaml)."""

    backend: str = MISSING  # "sam"
    model_type: str = MISSING  # a key of segment_anything.sam_model_registry
    checkpoint: str | None = MISSING  # path of the official .pth for model_type; under models/ in the pipeline
    device: str = MISSING  # "auto" = cuda when available, else cpu; or any torch device
    generator: SamGeneratorConfig = MISSING


@dataclass
class SamPromptedConfig:
    """The `sam_prompted` backend (conf/proposals/sam_prompted.yaml)."""

    backend: str = MISSING  # "sam_prompted"
    model_type: str = MISSING
    checkpoint: str | None = MISSING
    device: str = MISSING
    prompts_per_batch: int = MISSING  # prompts decoded together (memory vs speed)
    prompts: DepthPromptConfig = MISSING
    mask_filter: MaskFilterConfig = MISSING

    def __post_init__(self) -> None:
        require_positive({"prompts_per_batch": self.prompts_per_batch}, "proposals")


@dataclass
class Sam2GeneratorConfig(SamGeneratorConfig):
    """Every `SAM2AutomaticMaskGenerator` parameter but model/point_grids/output_mode (conf/proposals/sam2.yaml):
    SAM's, and three of its own."""

    mask_threshold: float = MISSING  # mask logits above this are the mask
    use_m2m: bool = MISSING  # refine each mask once more, prompted with its own low-resolution logits
    multimask_output: bool = MISSING  # three masks per point prompt (false: one)


@dataclass
class Sam2Config:
    """The `sam2` backend (conf/proposals/sam2.yaml)."""

    backend: str = MISSING  # "sam2"
    model_cfg: str = MISSING  # a model config the sam2 package ships, e.g. configs/sam2.1/sam2.1_hiera_t.yaml
    checkpoint: str | None = MISSING  # path of the official .pt for model_cfg; under models/ in the pipeline
    device: str = MISSING  # "auto" = cuda when available, else cpu; or any torch device
    hydra_overrides_extra: list[str] = MISSING  # build_sam2's: Hydra overrides of model_cfg, [] for Meta's files
    generator: Sam2GeneratorConfig = MISSING


# The proposal backends by name (`proposals.backend`, a record's `backend`); the name picks the schema.
PROPOSAL_SCHEMAS: dict[str, type] = {
    "geometric": GeometricConfig,
    "sam": SamConfig,
    "sam_prompted": SamPromptedConfig,
    "sam2": Sam2Config,
}
PROPOSAL_BACKENDS = tuple(PROPOSAL_SCHEMAS)
ProposalsConfig = GeometricConfig | SamConfig | SamPromptedConfig | Sam2Config


@dataclass
class SerialExecutorConfig:
    """The masks stage proposes one frame at a time in its own process (conf/executor/serial.yaml)."""

    kind: str = MISSING  # "serial"


@dataclass
class ProcessesExecutorConfig:
    """The masks stage proposes on local worker processes (conf/executor/processes.yaml)."""

    kind: str = MISSING  # "processes"
    workers: int | None = MISSING  # worker processes, >= 1; null = the cores this process may use

    def __post_init__(self) -> None:
        require(
            self.workers is None or self.workers >= 1, "executor.workers", f"must be null or >= 1, got {self.workers}"
        )


@dataclass
class RayExecutorConfig:
    """The masks stage proposes on a Ray cluster (conf/executor/ray.yaml)."""

    kind: str = MISSING  # "ray"
    address: str | None = MISSING  # cluster to join ("auto", "ray://head:10001"); null = start a local one
    num_cpus: int | None = MISSING  # CPUs of the local cluster, >= 1; null = all cores (ignored with `address`)
    max_retries: int = MISSING  # resubmissions of a frame whose worker process or node was lost, >= 0
    gpus_per_actor: float = MISSING  # SAM backends: GPUs each model actor holds (1 = one actor per GPU); 0 = CPU
    actors: int | None = MISSING  # SAM backends: model actors, >= 1; null = cluster GPUs / gpus_per_actor (CPUs at 0)

    def __post_init__(self) -> None:
        require(
            self.num_cpus is None or self.num_cpus >= 1,
            "executor.num_cpus",
            f"must be null or >= 1, got {self.num_cpus}",
        )
        require(self.max_retries >= 0, "executor.max_retries", f"must be >= 0, got {self.max_retries}")
        require(
            math.isfinite(self.gpus_per_actor) and self.gpus_per_actor >= 0,
            "executor.gpus_per_actor",
            f"must be finite and >= 0, got {self.gpus_per_actor}",
        )
        require(self.actors is None or self.actors >= 1, "executor.actors", f"must be null or >= 1, got {self.actors}")


# Where the masks stage runs its proposer (`executor.kind`; binpick/proposals/executors.py).
EXECUTOR_SCHEMAS: dict[str, type] = {
    "serial": SerialExecutorConfig,
    "processes": ProcessesExecutorConfig,
    "ray": RayExecutorConfig,
}
ExecutorConfig = SerialExecutorConfig | ProcessesExecutorConfig | RayExecutorConfig


@dataclass
class WeightsConfig:
    """Weights of the per-mask terms (one of the thesis's weight configurations), each finite and >= 0."""

    depth: float = MISSING
    var: float = MISSING
    area: float = MISSING
    shape: float = MISSING
    border: float = MISSING
    sam_iou: float = MISSING
    sam_stability: float = MISSING
    occlusion: float = MISSING  # beyond the thesis: binpick/scoring/surroundings.py
    separation: float = MISSING
    metric_area: float = MISSING  # beyond the thesis: the area in square metres against the frame's typical object

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            require(math.isfinite(value) and value >= 0, f"weights.{name}", f"must be finite and >= 0, got {value}")
        require(
            any(value > 0 for value in vars(self).values()),
            "weights",
            "every weight is 0: every mask would score 0 and the choice would be a tie-break",
        )


@dataclass
class FilterConfig:
    """The pre-filter on the proposer's confidence: keep masks strictly above each threshold (null: no filter)."""

    predicted_iou_above: float | None = MISSING
    stability_score_above: float | None = MISSING

    def __post_init__(self) -> None:
        for name in ("predicted_iou_above", "stability_score_above"):
            value = getattr(self, name)
            if value is not None:
                require(
                    math.isfinite(value) and 0 <= value < 1,
                    f"filter.{name}",
                    f"must be null or in [0, 1) (a threshold of 1 or more keeps nothing), got {value}",
                )


@dataclass
class AreaConfig:
    """Which area penalty the score uses: "range" (2-5 %), "upper_limit" (> 15 %) or "gt_relative"."""

    mode: str = MISSING

    def __post_init__(self) -> None:
        require(self.mode in AREA_MODES, "area.mode", f"must be one of {list(AREA_MODES)}, got {self.mode!r}")


@dataclass
class ScoreOutputConfig:
    """What the score stage writes besides the metrics."""

    ranked_frame: str | None = MISSING  # frame of the ranked-candidates view; null = the first frame
    top_k: int = MISSING  # candidates in the ranked view, >= 1

    def __post_init__(self) -> None:
        require(self.top_k >= 1, "output.top_k", f"must be >= 1, got {self.top_k}")


@dataclass
class PreviewConfig:
    n_frames: int = MISSING  # frames shown in the dataset preview image, >= 1

    def __post_init__(self) -> None:
        require(self.n_frames >= 1, "preview.n_frames", f"must be >= 1, got {self.n_frames}")


@dataclass
class PickConfig:
    """The pick pose of a chosen mask and the single-frame pick (conf/pick/default.yaml)."""

    surface_tolerance_mm: float = MISSING  # distance from the mask's dominant plane of its pickable surface, > 0
    disc_radius_mm: float = MISSING  # radius of the plane-fit disc around the contact point, > 0
    min_plane_points: int = MISSING  # valid-depth pixels (and inliers) a plane fit needs, >= 3
    top_k: int = MISSING  # ranked candidates a single-frame pick returns, each with its pose, >= 1

    def __post_init__(self) -> None:
        require_positive(
            {"surface_tolerance_mm": self.surface_tolerance_mm, "disc_radius_mm": self.disc_radius_mm}, "pick"
        )
        require(self.min_plane_points >= 3, "pick.min_plane_points", f"must be >= 3, got {self.min_plane_points}")
        require(self.top_k >= 1, "pick.top_k", f"must be >= 1, got {self.top_k}")


@dataclass
class TrialConfig:
    """The physics pick trial (binpick/trial/suction.py, conf/trial/default.yaml)."""

    settle_steps: int = MISSING  # simulation steps (1/240 s) the rebuilt scene settles, >= 0
    settle_tolerance_mm: float = MISSING  # an object moving more while settling is reported, > 0
    approach_distance_mm: float = MISSING  # the cup's ray starts this far before the contact point, > 0
    seal_angle_deg: float = MISSING  # largest angle between the surface normal and the approach for a seal
    cup_radius_mm: float = MISSING  # the suction cup's radius: the surface under it must be flat to seal, > 0
    seal_flatness_mm: float = MISSING  # largest plane-fit RMS of the surface under the cup for a seal, > 0
    holding_force_weights: float = MISSING  # the cup's holding force, in weights of the held object, > 0
    lift_height_mm: float = MISSING  # how far the cup rises, > 0
    lift_steps: int = MISSING  # steps the rise takes, >= 1
    hold_steps: int = MISSING  # steps the cup then holds still, >= 0
    lifted_tolerance_mm: float = MISSING  # lifted: risen at least lift_height_mm less this, in [0, lift_height_mm)
    max_disturbance_mm: float = MISSING  # a lift moving another object farther drags it: a failure, > 0
    density_kg_m3: float = MISSING  # object mass = mesh volume x density, > 0
    figure_frames: int = MISSING  # frames of the before/after-lift figure, spread over the dataset, >= 0

    def __post_init__(self) -> None:
        require_positive(
            {
                k: getattr(self, k)
                for k in (
                    "settle_tolerance_mm",
                    "approach_distance_mm",
                    "cup_radius_mm",
                    "seal_flatness_mm",
                    "holding_force_weights",
                    "lift_height_mm",
                    "max_disturbance_mm",
                    "density_kg_m3",
                )
            },
            "trial",
        )
        require(0 < self.seal_angle_deg < 90, "trial.seal_angle_deg", f"must be in (0, 90), got {self.seal_angle_deg}")
        require(
            self.settle_steps >= 0 and self.hold_steps >= 0 and self.lift_steps >= 1 and self.figure_frames >= 0,
            "trial",
            "settle_steps, hold_steps and figure_frames must be >= 0, lift_steps >= 1",
        )
        require(
            0 <= self.lifted_tolerance_mm < self.lift_height_mm,
            "trial.lifted_tolerance_mm",
            f"must be in [0, lift_height_mm), got {self.lifted_tolerance_mm}",
        )


@dataclass
class CellShiftConfig:
    """The cell-shift benchmark (binpick/shift/cells.py, conf/cell_shift/default.yaml)."""

    seed: int = MISSING  # the generator seed of every setting's scenes; not the default data's (synth.seed)
    scenes: int = MISSING  # scenes 0 .. scenes - 1 of every setting, >= 1
    settings: dict[str, dict[str, Any]] = MISSING  # name -> the generator values it changes (SynthConfig fields)
    filter: FilterConfig = MISSING  # its pre-filter, not the pipeline's (conf/cell_shift/default.yaml says why)
    area: AreaConfig = MISSING  # its area mode, likewise

    def __post_init__(self) -> None:
        require(self.scenes >= 1, "cell_shift.scenes", f"must be >= 1, got {self.scenes}")
        require(len(self.settings) > 0, "cell_shift.settings", "at least one setting is needed")
        for name in self.settings:
            require_safe_name(name, f"cell_shift.settings.{name}")


@dataclass
class EpisodesConfig:
    """Bin-clearing episodes (binpick/trial/episodes.py, conf/episodes/default.yaml)."""

    configurations: list[str] = MISSING  # keys of `configurations` cleared with (by the score stage)
    scenes: int = MISSING  # the generator's scenes 0 .. scenes - 1, each cleared once per configuration, >= 1
    attempts_per_object: float = MISSING  # an episode stops after ceil(this x its bricks) attempts, >= 1

    def __post_init__(self) -> None:
        require(self.scenes >= 1, "episodes.scenes", f"must be >= 1, got {self.scenes}")
        require(
            math.isfinite(self.attempts_per_object) and self.attempts_per_object >= 1,
            "episodes.attempts_per_object",
            f"must be finite and >= 1, got {self.attempts_per_object}",
        )


@dataclass
class TuneConfig:
    """Weights tuned on folds of scenes (binpick/scoring/tuning.py, conf/tune/default.yaml)."""

    baseline: str = MISSING  # the configuration the report compares `tuned` with (a key of configurations)
    folds: int = MISSING  # k: scenes are dealt into k folds, each evaluated with weights tuned on the others, >= 2
    trials_per_fold: int = MISSING  # TPE trials of each tuning, >= 1
    seed: int = MISSING  # of the fold split and of the TPE sampler
    pickable_share: float = MISSING  # objective = (1 - share) * mean F1 + share * pickable rate, in [0, 1]
    fixed_weight: dict[str, float] = MISSING  # the weights not tuned, at these values
    max_weight: dict[str, float] = MISSING  # the weights tuned, each in [0, max]; with fixed_weight, every weight once

    def __post_init__(self) -> None:
        require(self.folds >= 2, "tune.folds", f"must be >= 2, got {self.folds}")
        require(self.trials_per_fold >= 1, "tune.trials_per_fold", f"must be >= 1, got {self.trials_per_fold}")
        require_fraction(self.pickable_share, "tune.pickable_share")
        names = [f.name for f in fields(WeightsConfig)]
        require(
            len(self.max_weight) > 0 and sorted([*self.fixed_weight, *self.max_weight]) == sorted(names),
            "tune.max_weight",
            f"with tune.fixed_weight, needs every weight of {names} once and at least one "
            f"tuned, got {list(self.fixed_weight)} fixed and {list(self.max_weight)} tuned",
        )
        require_positive(dict(self.max_weight), "tune.max_weight")
        require(
            all(math.isfinite(v) and v >= 0 for v in self.fixed_weight.values()),
            "tune.fixed_weight",
            f"must be finite and >= 0, got {dict(self.fixed_weight)}",
        )


@dataclass
class ReportConfig:
    """The report stage (conf/report/default.yaml); configuration names are keys of `configurations`."""

    overlay_configuration: str = MISSING  # whose best masks the overlay montage shows against the topmost
    overlay_frames: int = MISSING  # frames in the montage, evenly spaced over the dataset
    ranked_configuration: str = MISSING  # whose ranked candidates are drawn
    bootstrap_resamples: int = MISSING  # resamples of the frames for the 95 % intervals
    seed: int = MISSING
    # Table 2 (per object of one frame): its frame; null = the dataset's ninth frame (the
    # counterpart of the thesis's brick_0_008), or its last when it has fewer.
    table2_frame: str | None = MISSING
    # Table 4 (the topmost mask per frame): its frames; [] = `table4_frame_count` frames
    # evenly spaced over the dataset.
    table4_frames: list[str] = MISSING
    table4_frame_count: int = MISSING

    def __post_init__(self) -> None:
        require(self.overlay_frames >= 1, "report.overlay_frames", f"must be >= 1, got {self.overlay_frames}")
        require(
            self.table4_frame_count >= 1, "report.table4_frame_count", f"must be >= 1, got {self.table4_frame_count}"
        )
        require(
            self.bootstrap_resamples >= 1, "report.bootstrap_resamples", f"must be >= 1, got {self.bootstrap_resamples}"
        )


@dataclass
class Config:
    """The whole pipeline's configuration (conf/config.yaml, composed into params.yaml).

    `configurations` holds the weight configurations the pipeline scores, one score stage
    each, in table order. `weights` is the single configuration of a manual
    `stages/score.py` run (conf/score.yaml selects it); the pipeline leaves it null.
    """

    dataset: DatasetConfig = MISSING
    synth: SynthConfig = MISSING
    # One of PROPOSAL_SCHEMAS, chosen by its `backend` key: checked against that schema by
    # `binpick.core.compose.to_config` (OmegaConf has no union of structured configs).
    proposals: Any = MISSING
    # One of EXECUTOR_SCHEMAS, chosen by its `kind` key (checked as `proposals` is). It changes
    # no result, so no DVC stage tracks it (conf/executor/serial.yaml says why).
    executor: Any = MISSING
    preview: PreviewConfig = MISSING
    filter: FilterConfig = MISSING
    area: AreaConfig = MISSING
    output: ScoreOutputConfig = MISSING
    configurations: dict[str, WeightsConfig] = MISSING
    # Configurations scored a second time with every proposal a candidate (no pre-filter):
    # thesis Tables 3 and 5. One `score_without_prefilter` stage each.
    without_prefilter: list[str] = MISSING
    pick: PickConfig = MISSING
    trial: TrialConfig = MISSING
    episodes: EpisodesConfig = MISSING
    cell_shift: CellShiftConfig = MISSING
    tune: TuneConfig = MISSING
    report: ReportConfig = MISSING
    weights: WeightsConfig | None = None

    def __post_init__(self) -> None:
        require(len(self.configurations) > 0, "configurations", "at least one weight configuration is needed")
        for name in self.configurations:
            require_safe_name(name, f"configurations.{name}")
        require(
            WITHOUT_PREFILTER not in self.configurations,
            f"configurations.{WITHOUT_PREFILTER}",
            "the name is taken: results/<dataset>/<backend>/without_prefilter/ holds the runs without the pre-filter",
        )
        require(len(self.without_prefilter) > 0, "without_prefilter", "at least one configuration is needed (Table 3)")
        for name in self.episodes.configurations:
            require(
                name in self.configurations,
                "episodes.configurations",
                f"{name!r} is not a key of configurations {list(self.configurations)}",
            )
        require(
            self.tune.baseline in self.configurations,
            "tune.baseline",
            f"{self.tune.baseline!r} is not one of the configurations {list(self.configurations)}",
        )
        require(
            TUNED not in self.configurations,
            f"configurations.{TUNED}",
            "the name is taken: the tune stage writes results/<dataset>/<backend>/tuned/",
        )
        for name in self.without_prefilter:
            require(
                name in self.configurations,
                "without_prefilter",
                f"{name!r} is not one of the configurations {list(self.configurations)}",
            )
        for key in ("overlay_configuration", "ranked_configuration"):
            value = getattr(self.report, key)
            require(
                value in self.configurations,
                f"report.{key}",
                f"{value!r} is not one of the configurations {list(self.configurations)}",
            )
