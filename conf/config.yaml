# Composed by every stage script (stages/*.py). Override on the command line, e.g.
#   python stages/preview.py dataset=sileane dataset.root=/data/sileane/brick
defaults:
  - config_schema
  - dataset: synthetic_bricks
  - synth: default
  - proposals: geometric
  - report: default
  - override hydra/job_logging: stdout
  - _self_

hydra:
  run:
    dir: .
  output_subdir: null
