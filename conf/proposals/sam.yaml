# Backend "sam": SamAutomaticMaskGenerator over the whole RGB image (binpick/proposals/sam.py,
# schema SamConfig). Select with `proposals=sam proposals.checkpoint=models/sam_vit_b_01ec64.pth`.
#
# The checkpoint is never downloaded: get the official file for model_type from
# https://github.com/facebookresearch/segment-anything#model-checkpoints
# (vit_b: sam_vit_b_01ec64.pth, vit_l: sam_vit_l_0b3195.pth, vit_h: sam_vit_h_4b8939.pth).
#
# The thesis used ViT-B and filtered the generator's masks afterwards (predicted_iou > 0.8
# and stability_score > 0.9, the pipeline's pre-filter). The generator's own thresholds
# below are SAM's defaults (0.88 / 0.95), stricter than that pre-filter; lower them here
# (e.g. to 0.8 / 0.9, or 0 / 0 to keep everything) to let the pre-filter decide.
backend: sam
model_type: vit_b  # vit_b, vit_l, vit_h (or default = vit_h)
checkpoint: null  # the .pth of model_type; in the DVC pipeline a file under models/ (tracked as a dependency)
device: auto  # auto = cuda when available, else cpu
generator:  # SamAutomaticMaskGenerator's parameters, SAM's defaults
  points_per_side: 32  # a 32 x 32 grid of point prompts
  points_per_batch: 64  # prompts decoded together (memory vs speed)
  pred_iou_thresh: 0.88  # keep predicted_iou > this (0 disables)
  stability_score_thresh: 0.95  # keep stability_score >= this (0 disables)
  stability_score_offset: 1.0
  box_nms_thresh: 0.7
  crop_n_layers: 0  # > 0: run again on image crops
  crop_nms_thresh: 0.7
  crop_overlap_ratio: 0.3413333333333333  # 512 / 1500
  crop_n_points_downscale_factor: 1
  min_mask_region_area: 0  # pixels; > 0 removes small islands and holes
