# The thesis's pre-filter: predicted_iou > 0.8 and stability_score > 0.9.
predicted_iou_above: 0.8
stability_score_above: 0.9
