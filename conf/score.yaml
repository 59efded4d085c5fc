# Primary config of a manual stages/score.py run: the pipeline's config plus the one
# weight configuration to score (`weights`). Results go to Hydra's output folders, not to
# the DVC pipeline's results/ (see the README: "Sweeps").
#   python stages/score.py weights=final
#   python stages/score.py -m weights=depth_only,final filter=none,sam_confidence
#   python stages/score.py weights=final weights.border=8
defaults:
  - config
  - weights: final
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
        exclude_keys: [dataset.root, synth.out_dir]
