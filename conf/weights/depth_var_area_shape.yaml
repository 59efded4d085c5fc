# Thesis Table 11: adds Polsby-Popper compactness.
depth: 30
var: 0.5
area: 5
shape: 1.5
border: 0
sam_iou: 1
sam_stability: 1
occlusion: 0  # beyond the thesis (binpick/scoring/surroundings.py): not in the thesis's configurations
separation: 0
metric_area: 0
