# The report stage (stages/report.py). dvc.yaml generates one score stage per entry of
# `configurations` (conf/weights/<name>.yaml), so this list is the pipeline's ablation.
configurations:
  - depth_only
  - depth_var
  - depth_var_area
  - depth_var_area_shape
  - depth_var_area_shape_border
  - final
overlay_configuration: final  # whose best masks the overlay montage shows against the topmost
overlay_frames: 6  # frames in the montage, evenly spaced over the dataset
ranked_configuration: final  # whose ranked candidates (of its ranked frame) are drawn
bootstrap_resamples: 2000  # resamples of the frames for the 95 % intervals
seed: 0
