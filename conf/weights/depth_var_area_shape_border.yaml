# Thesis Table 11: adds the border penalty.
depth: 30
var: 0.5
area: 5
shape: 1.5
border: 6
sam_iou: 1
sam_stability: 1
