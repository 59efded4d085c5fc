dataset:
  name: synthetic_bricks
  format: sileane
  root: data/synthetic_bricks
  scenes: []
  masks_on_depth_only: false
  models: data/synthetic_bricks
synth:
  out_dir: data/synthetic_bricks
  format: sileane
  seed: 0
  n_scenes: 30
  width: 640
  height: 480
  focal_px: 1000.0
  camera_location_m:
  - 0.0
  - -0.11
  - 1.0
  camera_tilt_deg: 3.0
  clip_m:
  - 0.75
  - 1.1
  min_bricks: 4
  max_bricks: 12
  brick_size_m:
  - 0.1
  - 0.05
  - 0.035
  n_holes: 3
  hole_radius_m: 0.011
  bin_inner_size_m:
  - 0.5
  - 0.4
  bin_wall_height_m: 0.1
  noise_sigma_m: 0.0005
  noise_sigma_quadratic_per_m: 0.001
  edge_jump_m: 0.01
  dropout_blobs: 6
  depth_sensor: gaussian
  projector_baseline_m: 0.075
  dropout_share: 0.5
  bin_hue_offset:
  - 0.2
  - 0.8
  light_scale: 1.0
proposals:
  backend: geometric
  depth_jump_m: 0.008
  depth_jump_span_px: 2
  depth_slope_px: 2
  normal_smoothing_px: 3.0
  normal_step_px: 3
  crease_angle_deg: 45.0
  convex_crease_weight: 0.5
  color_edge_weight: 0.6
  color_contrast: 60.0
  thresholds:
  - 0.15
  - 0.3
  - 0.45
  - 0.55
  - 0.7
  - 0.85
  min_region_px: 15
  min_area_fraction: 0.0005
  max_area_fraction: 0.95
  nms_iou: 0.9
  max_pixels: 614400
executor:
  kind: serial
filter:
  predicted_iou_above: 0.8
  stability_score_above: 0.9
area:
  mode: range
configurations:
  depth_only:
    depth: 30
    var: 0
    area: 0
    shape: 0
    border: 0
    sam_iou: 0
    sam_stability: 0
    occlusion: 0
    separation: 0
    metric_area: 0
  depth_var:
    depth: 30
    var: 0.5
    area: 0
    shape: 0
    border: 0
    sam_iou: 1
    sam_stability: 1
    occlusion: 0
    separation: 0
    metric_area: 0
  depth_var_area:
    depth: 30
    var: 0.5
    area: 5
    shape: 0
    border: 0
    sam_iou: 1
    sam_stability: 1
    occlusion: 0
    separation: 0
    metric_area: 0
  depth_var_area_shape:
    depth: 30
    var: 0.5
    area: 5
    shape: 1.5
    border: 0
    sam_iou: 1
    sam_stability: 1
    occlusion: 0
    separation: 0
    metric_area: 0
  depth_var_area_shape_border:
    depth: 30
    var: 0.5
    area: 5
    shape: 1.5
    border: 6
    sam_iou: 1
    sam_stability: 1
    occlusion: 0
    separation: 0
    metric_area: 0
  final:
    depth: 30
    var: 0
    area: 5
    shape: 1.5
    border: 10
    sam_iou: 0.5
    sam_stability: 0.5
    occlusion: 0
    separation: 0
    metric_area: 0
  final_occlusion_separation:
    depth: 30
    var: 0
    area: 5
    shape: 1.5
    border: 10
    sam_iou: 0.5
    sam_stability: 0.5
    occlusion: 2
    separation: 2
    metric_area: 0
  final_metric_area:
    depth: 30
    var: 0
    area: 0
    shape: 1.5
    border: 10
    sam_iou: 0.5
    sam_stability: 0.5
    occlusion: 0
    separation: 0
    metric_area: 5
pick:
  surface_tolerance_mm: 2.0
  disc_radius_mm: 10.0
  min_plane_points: 30
  top_k: 5
trial:
  settle_steps: 240
  settle_tolerance_mm: 3.0
  approach_distance_mm: 50.0
  seal_angle_deg: 25.0
  cup_radius_mm: 10.0
  seal_flatness_mm: 2.0
  holding_force_weights: 3.0
  lift_height_mm: 100.0
  lift_steps: 240
  hold_steps: 120
  lifted_tolerance_mm: 10.0
  max_disturbance_mm: 20.0
  density_kg_m3: 1000.0
  figure_frames: 3
episodes:
  configurations:
  - final
  - depth_only
  scenes: 5
  attempts_per_object: 2.0
cell_shift:
  filter:
    predicted_iou_above: 0.8
    stability_score_above: 0.9
  area:
    mode: range
  seed: 1
  scenes: 8
  settings:
    home: {}
    camera_0.7m:
      camera_location_m:
      - 0.0
      - -0.077
      - 0.7
      clip_m:
      - 0.45
      - 0.8
    camera_1.5m:
      camera_location_m:
      - 0.0
      - -0.165
      - 1.5
      clip_m:
      - 1.25
      - 1.6
    focal_600px:
      focal_px: 600.0
    focal_1400px:
      focal_px: 1400.0
    resolution_1280x960:
      width: 1280
      height: 960
      focal_px: 2000.0
    parts_half:
      brick_size_m:
      - 0.05
      - 0.025
      - 0.0175
      hole_radius_m: 0.0055
    parts_double:
      brick_size_m:
      - 0.2
      - 0.1
      - 0.07
      hole_radius_m: 0.022
      min_bricks: 3
      max_bricks: 6
    holes_1:
      n_holes: 1
    holes_2:
      n_holes: 2
    bin_small:
      bin_inner_size_m:
      - 0.35
      - 0.28
    bin_large:
      bin_inner_size_m:
      - 0.6
      - 0.45
    bin_same_hue:
      bin_hue_offset:
      - 0.0
      - 0.04
    light_dim:
      light_scale: 0.5
    light_bright:
      light_scale: 1.5
    clutter_2:
      min_bricks: 2
      max_bricks: 3
    clutter_20:
      min_bricks: 18
      max_bricks: 20
    kinect:
      depth_sensor: kinect
    realsense_30:
      depth_sensor: realsense
      dropout_share: 0.3
    realsense_50:
      depth_sensor: realsense
      dropout_share: 0.5
    realsense_70:
      depth_sensor: realsense
      dropout_share: 0.7
    far_small_parts:
      camera_location_m:
      - 0.0
      - -0.143
      - 1.3
      clip_m:
      - 1.05
      - 1.4
      brick_size_m:
      - 0.05
      - 0.025
      - 0.0175
      hole_radius_m: 0.0055
      n_holes: 2
    dim_realsense_clutter:
      light_scale: 0.6
      depth_sensor: realsense
      dropout_share: 0.5
      min_bricks: 14
      max_bricks: 18
tune:
  baseline: final
  folds: 5
  trials_per_fold: 200
  seed: 0
  pickable_share: 0.5
  fixed_weight:
    depth: 30.0
  max_weight:
    var: 10.0
    area: 20.0
    shape: 10.0
    border: 30.0
    sam_iou: 10.0
    sam_stability: 10.0
    occlusion: 20.0
    separation: 20.0
    metric_area: 20.0
report:
  overlay_configuration: final
  overlay_frames: 6
  ranked_configuration: final
  bootstrap_resamples: 2000
  seed: 0
  table2_frame: null
  table4_frames: []
  table4_frame_count: 6
without_prefilter:
- final
preview:
  n_frames: 4
output:
  ranked_frame: null
  top_k: 10
