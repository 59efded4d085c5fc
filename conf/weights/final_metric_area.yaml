# The thesis's final configuration with its area term in world units (beyond the thesis): the
# image-relative area term (2 %-5 % of the image, a camera constant) off, and the same weight on
# the mask's area in square metres against the frame's typical object area, estimated from the
# frame's own candidates (binpick/scoring/features.py: typical_object_area_m2, metric_area_score).
# Set by hand, not tuned; measured on the cell-shift benchmark (conf/cell_shift/default.yaml).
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
