# Backend "sam2": SAM 2's SAM2AutomaticMaskGenerator over the whole RGB image (binpick/proposals/sam2.py,
# schema Sam2Config). Select with `proposals=sam2 proposals.checkpoint=models/sam2.1_hiera_tiny.pt`.
#
# The checkpoint is never downloaded: get the official file for model_cfg from
# https://github.com/facebookresearch/sam2#download-checkpoints (sam2.1_hiera_tiny.pt,
# sam2.1_hiera_small.pt, sam2.1_hiera_base_plus.pt, sam2.1_hiera_large.pt) and set model_cfg to
# its config: configs/sam2.1/sam2.1_hiera_t.yaml, _s, _b+ or _l (configs/sam2/... for SAM 2.0 files).
#
# The generator's thresholds below are its defaults (0.8 / 0.95), stricter than the pipeline's
# pre-filter (0.8 / 0.9) on stability; lower them here to let the pre-filter decide.
backend: sam2
model_cfg: configs/sam2.1/sam2.1_hiera_t.yaml  # a config the sam2 package ships (Hydra composes it)
checkpoint: null  # the .pt of model_cfg; in the DVC pipeline a file under models/ (tracked as a dependency)
device: auto  # auto = cuda when available, else cpu
hydra_overrides_extra: []  # build_sam2's overrides of model_cfg; Meta's checkpoints need none
generator:  # SAM2AutomaticMaskGenerator's parameters, its defaults
  points_per_side: 32  # a 32 x 32 grid of point prompts
  points_per_batch: 64  # prompts decoded together (memory vs speed)
  pred_iou_thresh: 0.8  # keep predicted_iou > this (0 disables)
  stability_score_thresh: 0.95  # keep stability_score >= this (0 disables)
  stability_score_offset: 1.0
  mask_threshold: 0.0
  box_nms_thresh: 0.7
  crop_n_layers: 0  # > 0: run again on image crops
  crop_nms_thresh: 0.7
  crop_overlap_ratio: 0.3413333333333333  # 512 / 1500
  crop_n_points_downscale_factor: 1
  min_mask_region_area: 0  # pixels; > 0 removes small islands and holes
  use_m2m: false  # true: one more decoding per mask, prompted with its own logits
  multimask_output: true
