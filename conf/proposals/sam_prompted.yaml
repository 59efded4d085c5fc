# Backend "sam_prompted": SAM prompted with boxes and points derived from the depth map, one
# image embedding per frame (binpick/proposals/sam.py, schema SamPromptedConfig; how the
# prompts are derived: the docstring of depth_regions). Select with
# `proposals=sam_prompted proposals.checkpoint=models/sam_vit_b_01ec64.pth`.
#
# The checkpoint is never downloaded: get the official file for model_type from
# https://github.com/facebookresearch/segment-anything#model-checkpoints
# (vit_b: sam_vit_b_01ec64.pth, vit_l: sam_vit_l_0b3195.pth, vit_h: sam_vit_h_4b8939.pth).
backend: sam_prompted
model_type: vit_b  # vit_b, vit_l, vit_h (or default = vit_h)
checkpoint: null  # the .pth of model_type; in the DVC pipeline a file under models/ (tracked as a dependency)
device: auto  # auto = cuda when available, else cpu
prompts_per_batch: 64  # prompts decoded together (memory vs speed)
prompts:
  # A pixel is a depth discontinuity when a pixel within jump_window_px is nearer by more
  # than depth_jump_rel * its depth. Planes tilted more than atan(depth_jump_rel * fx /
  # jump_window_px) from the image plane count as discontinuities too (82 deg at fx 4507 px,
  # 45 deg at fx 600 px: use jump_window_px 1 on low-resolution cameras).
  depth_jump_rel: 0.005
  jump_window_px: 3
  slab_thickness_m: 0.02  # metres; regions spanning several slabs also prompt each slab's clusters
  min_region_area_px: 100  # pixels; smaller regions get no prompt
  max_prompts: 256  # per frame; each region gives a box and a point prompt, largest regions first
# SAM's own filters, as SamAutomaticMaskGenerator applies them, at SAM's defaults: stricter
# than the pipeline's pre-filter (predicted_iou > 0.8, stability_score > 0.9); lower them to
# let the pre-filter decide.
mask_filter:
  pred_iou_thresh: 0.88  # keep predicted_iou > this (0 disables)
  stability_score_thresh: 0.95  # keep stability_score >= this (0 disables)
  stability_score_offset: 1.0
  box_nms_thresh: 0.7
