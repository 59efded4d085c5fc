"""The cell-shift benchmark: the single-frame pick in bin-picking cells it was never tuned for.

A *setting* is the generator (`binpick.synth.generator`) with some of its values changed, one
factor at a time or a few together (conf/cell_shift/default.yaml): the camera's height, focal
length and resolution, the parts' size and holes, the bin, colours and light, clutter, the
depth sensor. Every setting, the unchanged `home` included, draws its scenes with the
benchmark's own seed, never the default data's, so no weight was tuned on any of its frames.

Per setting and scene the frame is rendered as the dataset's frames are, proposed and its
features computed once (`Picker.analyse`, weight-free), and every weight configuration chooses
its best mask among the same candidates (`binpick.scoring.scorer`, the score stage's
arithmetic: F1, IoU and pickable against the rendered ground truth, as in Table 11). The chosen
mask's pick pose is then tried in the physics trial on the scene's own objects
(`binpick.trial.suction.run_trial`): `success` is the share of frames whose chosen mask lifted
its own object. The analysis of a frame and the pose and trial of a chosen mask are kept in
the store of results computed once (`binpick.core.memo`), so that a weight edit ranks stored
analyses and simulates only masks no configuration chose before.
"""

import functools
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, replace

import numpy as np
import pandas as pd
from tqdm import tqdm

from binpick.core.code import code_and_libraries_sha256
from binpick.core.config import CellShiftConfig, PickConfig, SynthConfig, TrialConfig
from binpick.core.frame import Frame
from binpick.core.memo import Memo, key_sha256
from binpick.picking.picker import FrameAnalysis, Picker
from binpick.picking.pose import PickPose, pick_pose, pose_settings
from binpick.proposals.quality import MIN_VISIBLE_FRACTION, best_proposal_per_instance
from binpick.proposals.records import MaskRecord, decode_mask
from binpick.scoring.scorer import best_rows, candidates, pickable
from binpick.synth.generator import build_scene, render_scene, scene_frame
from binpick.trial import NO_POSE
from binpick.trial.evaluation import trial_settings, world_pick
from binpick.trial.suction import TrialScene, run_trial, trial_scene

SHIFT_CODE = "binpick/shift/cells.py"  # its import closure decides a setting's analyses and trials
FRAME_COLUMNS = [  # of `setting_results`, one row per setting, configuration and frame
    "setting",
    "configuration",
    "frame_id",
    "proposals",
    "proposal_best_iou",
    "candidates",
    "best_mask_id",
    "best_iou",
    "best_f1",
    "best_pickable",
    "trial_outcome",
    "success",
]
SUMMARY_MEANS = ("best_iou", "best_f1", "best_pickable", "success")  # the metrics file's means per setting


@dataclass(frozen=True)
class ShiftedFrame:
    """One frame of a setting: its weight-free analysis (without its records: they are the
    proposals, stored once apart), the proposals' mean best IoU over the
    objects at least MIN_VISIBLE_FRACTION visible (NaN without one: thesis Table 1's headline
    figure), and the stored pose and trial of each chosen mask (`chosen_pick`)."""

    analysis: FrameAnalysis
    proposal_best_iou: float
    chosen_pick: Callable[[int], str]  # mask_id -> its trial's outcome, or NO_POSE


def setting_synth(home: SynthConfig, overrides: Mapping[str, object], cfg: CellShiftConfig) -> SynthConfig:
    """The generator of a setting: `home` with the setting's `overrides` (field -> value, checked
    as any generator configuration is) and the benchmark's seed and scene count."""
    unknown = sorted(set(overrides) - set(asdict(home)))
    if unknown:
        raise ValueError(f"cell_shift.settings: {unknown} are not generator settings (binpick.core.config.SynthConfig)")
    return replace(home, **dict(overrides), seed=cfg.seed, n_scenes=cfg.scenes)


def _chosen_pick(
    frame_and_scene: Callable[[], tuple[Frame, TrialScene]],
    proposals: Callable[[], list[MaskRecord]],
    analysis: FrameAnalysis,
    pick: PickConfig,
    trial: TrialConfig,
    mask_id: int,
) -> str:
    """The trial outcome of the mask `mask_id`'s pick pose, or NO_POSE."""
    frame, scene = frame_and_scene()
    pose = pick_pose(frame, decode_mask(proposals()[mask_id]), pick)
    if not isinstance(pose, PickPose):
        return NO_POSE
    matched = analysis.features.loc[analysis.features["mask_id"] == mask_id, "gt_instance_id"]
    suction = world_pick(frame.camera_to_world, pose.point_m, pose.normal, int(matched.iloc[0]))
    return run_trial(scene, suction, trial).outcome


def shifted_frame(
    synth: SynthConfig, index: int, picker: Picker, pick: PickConfig, trial: TrialConfig, memo: Memo, code: str
) -> ShiftedFrame:
    """Scene `index` of the setting `synth`: rendered only when the store lacks its analysis or
    the trial of a chosen mask (module docstring); its proposals are kept apart from the
    analysis, which depends on the pre-filter too."""

    @functools.cache
    def frame_and_scene() -> tuple[Frame, TrialScene]:
        live = build_scene(synth, index)
        try:
            rendered = render_scene(live, live.rng)[0]
            frame = scene_frame(live, rendered, live.name)
            objects = {o.segmentation_id: o.pose for o in rendered.objects}
            return frame, trial_scene(frame, objects, live.silhouettes.mesh, synth)
        finally:
            live.close()

    @functools.cache
    def proposals() -> list[MaskRecord]:  # apart from the analysis: another pre-filter shares them
        key = {"synth": synth, "scene": index, "code": code, **picker.proposer_identity()}
        return memo.get("shift_proposals", key, lambda: picker.propose(frame_and_scene()[0]))

    def analyse() -> tuple[FrameAnalysis, float]:
        frame = frame_and_scene()[0]
        analysis = picker.analyse(frame, proposals())
        best = best_proposal_per_instance(analysis.records, frame.instances or (), frame.ground_truth_defined)
        ious = [b.iou for b in best if b.visible_fraction is not None and b.visible_fraction >= MIN_VISIBLE_FRACTION]
        return replace(analysis, records=[]), float(np.mean(ious)) if ious else float("nan")

    state = {"synth": synth, "scene": index, "code": code, **picker.analysis_identity()}
    analysis, proposal_best_iou = memo.get("shift_analysis", state, analyse)
    settings = {"pick": pose_settings(pick), "trial": trial_settings(trial)}
    frame_key = key_sha256({**state, **settings})  # hashed once for the frame's chosen masks

    @functools.cache  # configurations often choose the same mask
    def chosen(mask_id: int) -> str:
        compute = functools.partial(_chosen_pick, frame_and_scene, proposals, analysis, pick, trial, mask_id)
        return memo.get("shift_pick", {"frame": frame_key, "mask_id": mask_id}, compute)

    return ShiftedFrame(analysis, proposal_best_iou, chosen)


def setting_results(
    name: str,
    frames: list[ShiftedFrame],
    picker: Picker,
    weights: Mapping[str, np.ndarray],
) -> pd.DataFrame:
    """Rows (FRAME_COLUMNS) of one setting: per configuration of `weights` (name -> (W,) weight
    vector) and frame, the best mask's metrics (as the score stage's per-frame table has them)
    and its trial's outcome (`success` 1.0 when it lifted its own object, else 0.0; NaN in a
    frame without candidates). Every configuration is ranked in one pass (`best_rows`)."""
    table = pd.concat([f.analysis.features for f in frames], ignore_index=True)
    entries = [f.analysis.frame_entry for f in frames]
    cands = candidates(table, entries, picker.config.filter, picker.config.area)
    best = best_rows(cands, np.array(list(weights.values())).reshape(len(weights), -1))  # (F', K)
    position = {int(frame): j for j, frame in enumerate(cands.candidate_frames)}
    counts = np.bincount(cands.frame_index, minlength=len(frames))
    rows = []
    for k, configuration in enumerate(weights):
        free = pickable(cands, best[:, k])
        for i, (frame, entry) in enumerate(zip(frames, entries)):
            row = {
                "setting": name,
                "configuration": configuration,
                "frame_id": entry["frame_id"],
                "proposals": entry["proposals"],
                "proposal_best_iou": frame.proposal_best_iou,
                "candidates": int(counts[i]),
            }
            j = position.get(i)
            if j is not None:
                chosen = int(best[j, k])
                evaluated = bool(cands.evaluated[j])
                outcome = frame.chosen_pick(int(cands.mask_id[chosen]))
                row |= {
                    "best_mask_id": int(cands.mask_id[chosen]),
                    "best_iou": cands.metrics["iou"][chosen] if evaluated else np.nan,
                    "best_f1": cands.metrics["f1"][chosen] if evaluated else np.nan,
                    "best_pickable": free[j],
                    "trial_outcome": outcome,
                    "success": float(outcome == "success"),
                }
            rows.append(row)
    return pd.DataFrame(rows, columns=FRAME_COLUMNS).astype({"best_mask_id": "Int64"})


def cell_shift_results(
    home: SynthConfig,
    cfg: CellShiftConfig,
    picker: Picker,
    weights: Mapping[str, np.ndarray],
    trial: TrialConfig,
    memo: Memo,
) -> pd.DataFrame:
    """FRAME_COLUMNS rows of every setting of `cfg` (in its order), scenes 0 .. cfg.scenes - 1 each."""
    code = code_and_libraries_sha256(SHIFT_CODE)
    tables = []
    for name, overrides in cfg.settings.items():
        synth = setting_synth(home, overrides, cfg)
        frames = [
            shifted_frame(synth, index, picker, picker.config.pick, trial, memo, code)
            for index in tqdm(range(cfg.scenes), desc=f"cell shift {name}", unit="frame")
        ]
        tables.append(setting_results(name, frames, picker, weights))
    return pd.concat(tables, ignore_index=True)


def cell_shift_summary(frames: pd.DataFrame) -> dict[str, dict[str, dict[str, float | None]]]:
    """Per setting and configuration the mean of each of SUMMARY_MEANS over the frames of
    `cell_shift_results` (None where no frame defines it), settings and configurations in
    their order there."""
    means = frames.groupby(["setting", "configuration"], sort=False)[list(SUMMARY_MEANS)].mean()
    summary: dict[str, dict] = {}
    for (setting, configuration), row in means.iterrows():
        summary.setdefault(setting, {})[configuration] = {
            m: None if pd.isna(row[m]) else float(row[m]) for m in SUMMARY_MEANS
        }
    return summary
