# Thesis Table 11: median depth alone (equals the topmost mask).
depth: 30
var: 0
area: 0
shape: 0
border: 0
sam_iou: 0
sam_stability: 0
occlusion: 0  # beyond the thesis (binpick/scoring/surroundings.py): not in the thesis's configurations
separation: 0
metric_area: 0
