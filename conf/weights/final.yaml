# The thesis's final configuration.
depth: 30
var: 0
area: 5
shape: 1.5
border: 10
sam_iou: 0.5
sam_stability: 0.5
occlusion: 0  # beyond the thesis (binpick/scoring/surroundings.py): not in the thesis's configurations
separation: 0
metric_area: 0
