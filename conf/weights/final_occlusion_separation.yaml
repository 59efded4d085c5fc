# The thesis's final configuration plus the occlusion and separation terms (binpick/scoring/surroundings.py),
# hand-set: 2 each, so a mask whose whole outline borders something nearer (or that stands out
# nowhere) loses as much as 6.7 cm of depth. Chosen among 0, 1, 2, 4, 8 on the generator's seed 7
# (benchmarks/terms_heldout.py), never on the default data.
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
