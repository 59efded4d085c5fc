# Thesis Table 11: depth, depth spread and SAM's confidence.
depth: 30
var: 0.5
area: 0
shape: 0
border: 0
sam_iou: 1
sam_stability: 1
occlusion: 0  # beyond the thesis (binpick/scoring/surroundings.py): not in the thesis's configurations
separation: 0
metric_area: 0
