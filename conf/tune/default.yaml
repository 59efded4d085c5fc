# Weights tuned on folds of scenes (schema binpick.core.config.TuneConfig; binpick/scoring/tuning.py).
# The tune stage deals the dataset's scenes into `folds` folds and tunes, for each fold, on the
# others with Optuna's TPE sampler, then evaluates on it: the report's `tuned` rows are those
# held-out choices. Searched: the weights of max_weight, each in [0, max]. The depth weight is
# fixed at the thesis's 30: the scores' order does not change when every weight is scaled by
# the same factor, so one weight is fixed.
baseline: final         # the report's tuning table gives tuned's difference to it (the stage does not read it)
folds: 5
trials_per_fold: 200
seed: 0
pickable_share: 0.5     # objective = 0.5 * mean F1 + 0.5 * pickable rate of the best mask, training frames
fixed_weight:
  depth: 30.0
max_weight:
  var: 10.0
  area: 20.0
  shape: 10.0
  border: 30.0
  sam_iou: 10.0
  sam_stability: 10.0
  occlusion: 20.0
  separation: 20.0
  metric_area: 20.0
