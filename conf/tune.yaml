# Primary config of a tuning by hand (stages/tune.py -m): the pipeline's config and Hydra's
# Optuna sweeper (TPE) over the weights of tune.max_weight (`weights` holds each trial's;
# the others are tune.fixed_weight's). Each trial returns the objective on the training frames
# (binpick/scoring/tuning.py); the best weights land in the sweep folder's
# optimization_results.yaml. The tune stage of `dvc repro` runs the same search in-process,
# once per fold (stages/tune.py says why).
#   python stages/tune.py -m                                   # tune on every frame
#   python stages/tune.py -m tune.fold=2                       # on every fold but fold 2
#   python stages/tune.py -m hydra.sweeper.n_trials=50 dataset=sileane dataset.root=/data/sileane/brick
defaults:
  - config
  - weights: final  # the trials override the weights of tune.max_weight
  - override hydra/sweeper: optuna
  - override hydra/job_logging: stdout
  - _self_

hydra:
  sweep:
    dir: multirun/tune/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  sweeper:
    direction: maximize
    study_name: tune
    n_trials: ${tune.trials_per_fold}
    n_jobs: 1
    sampler:
      seed: ${tune.seed}
    params:  # one per key of tune.max_weight, in its order (a test checks): binpick.scoring.tuning.search_space
      weights.var: interval(0.0, ${tune.max_weight.var})
      weights.area: interval(0.0, ${tune.max_weight.area})
      weights.shape: interval(0.0, ${tune.max_weight.shape})
      weights.border: interval(0.0, ${tune.max_weight.border})
      weights.sam_iou: interval(0.0, ${tune.max_weight.sam_iou})
      weights.sam_stability: interval(0.0, ${tune.max_weight.sam_stability})
      weights.occlusion: interval(0.0, ${tune.max_weight.occlusion})
      weights.separation: interval(0.0, ${tune.max_weight.separation})
