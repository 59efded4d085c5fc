# The cell-shift benchmark (binpick/shift/cells.py; schema binpick.core.config.CellShiftConfig):
# the generator (conf/synth/default.yaml) with some of its values changed, one factor at a time
# or a few together. Every setting draws scenes 0 .. scenes - 1 with this seed, never the
# default data's (synth.seed: 0), so no weight was tuned on its frames.
# The benchmark's pre-filter and area mode are its own, the thesis's (the same files as the
# pipeline's `filter` and `area` groups): a sweep of the pipeline's `filter` or `area` leaves it
# as it is; an edit of conf/filter/sam_confidence.yaml or conf/area/range.yaml reaches both.
defaults:
  - /filter@filter: sam_confidence
  - /area@area: range
  - _self_

seed: 1
scenes: 8
settings:
  home: {}  # the generator as the default data has it
  camera_0.7m: {camera_location_m: [0.0, -0.077, 0.7], clip_m: [0.45, 0.8]}
  camera_1.5m: {camera_location_m: [0.0, -0.165, 1.5], clip_m: [1.25, 1.6]}
  focal_600px: {focal_px: 600.0}
  focal_1400px: {focal_px: 1400.0}
  resolution_1280x960: {width: 1280, height: 960, focal_px: 2000.0}  # the same field of view, twice the pixels
  parts_half: {brick_size_m: [0.05, 0.025, 0.0175], hole_radius_m: 0.0055}
  parts_double: {brick_size_m: [0.2, 0.1, 0.07], hole_radius_m: 0.022, min_bricks: 3, max_bricks: 6}
  holes_1: {n_holes: 1}
  holes_2: {n_holes: 2}
  bin_small: {bin_inner_size_m: [0.35, 0.28]}
  bin_large: {bin_inner_size_m: [0.6, 0.45]}
  bin_same_hue: {bin_hue_offset: [0.0, 0.04]}  # bin and bricks of one colour
  light_dim: {light_scale: 0.5}
  light_bright: {light_scale: 1.5}
  clutter_2: {min_bricks: 2, max_bricks: 3}
  clutter_20: {min_bricks: 18, max_bricks: 20}
  kinect: {depth_sensor: kinect}
  realsense_30: {depth_sensor: realsense, dropout_share: 0.3}
  realsense_50: {depth_sensor: realsense, dropout_share: 0.5}
  realsense_70: {depth_sensor: realsense, dropout_share: 0.7}
  far_small_parts: {camera_location_m: [0.0, -0.143, 1.3], clip_m: [1.05, 1.4], brick_size_m: [0.05, 0.025, 0.0175], hole_radius_m: 0.0055, n_holes: 2}
  dim_realsense_clutter: {light_scale: 0.6, depth_sensor: realsense, dropout_share: 0.5, min_bricks: 14, max_bricks: 18}
