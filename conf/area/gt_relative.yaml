# Penalise the relative deviation from the dataset's mean ground-truth object area.
mode: gt_relative
