# The weight-free RGB-D proposer (binpick/proposals/geometric.py documents the method,
# binpick/core/config.py GeometricConfig every value's meaning and range).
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
thresholds: [0.15, 0.3, 0.45, 0.55, 0.7, 0.85]
min_region_px: 15
min_area_fraction: 0.0005
max_area_fraction: 0.95
nms_iou: 0.9
max_pixels: 614400  # twice 640x480 (the _px values above were chosen there): a larger frame is proposed resampled to it
