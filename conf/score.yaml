# Primary config of stages/score.py: scoring and evaluation of one weight configuration.
#   python stages/score.py weights=final
#   python stages/score.py -m weights=depth_only,final filter=none,sam_confidence
#   python stages/score.py weights=final weights.border=8
defaults:
  - score_schema
  - dataset: synthetic_bricks
  - proposals: geometric
  - weights: final
  - filter: sam_confidence
  - area: range
  - override hydra/job_logging: stdout
  - _self_

hydra:
  run:
    dir: outputs/score/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/score/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    config:
      override_dirname:
        kv_sep: "="
        item_sep: ","
        exclude_keys: [dataset.root]
