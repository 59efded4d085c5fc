# No pre-filter: every proposal is a candidate.
predicted_iou_above: null
stability_score_above: null
