# The dataset the DVC pipeline runs on; dvc.yaml passes these to every stage as the Hydra
# overrides `dataset=<name> dataset.root=<root>` (options: conf/dataset/*.yaml).
# Run the pipeline on your own data without editing a file:
#   dvc exp run --temp -S dataset.name=sileane -S dataset.root=/path/to/sileane/brick
#   dvc exp run --temp -S dataset.name=capture -S dataset.root=/path/to/captures
dataset:
  name: synthetic_bricks
  root: data/synthetic_bricks
# The proposal backend of the `masks` stage (conf/proposals/<name>.yaml holds its settings).
proposals: geometric
