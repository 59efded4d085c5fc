# The whole pipeline's configuration: every value of every stage. DVC composes it into
# params.yaml (its Hydra integration, `.dvc/config`), the file every DVC stage reads:
#   dvc exp run -S proposals=sam -S proposals.checkpoint=models/sam_vit_b_01ec64.pth
#   dvc exp run -S dataset=sileane -S dataset.root=/path/to/sileane/brick
#   dvc exp run --queue -S filter=none,sam_confidence -S configurations.final.border=6,10,14
# `dvc repro` after an edit here recomposes params.yaml in its first stage (`config`).
# Schema (types, ranges): binpick/core/config.py.
defaults:
  - dataset: synthetic_bricks
  - synth: default
  - proposals: geometric
  - executor: serial  # where the masks stage proposes (serial, processes, ray); changes no result, tracked by no stage
  - filter: sam_confidence
  - area: range
  # The weight configurations the pipeline scores (the score stage scores them all), in table order.
  - weights@configurations.depth_only: depth_only
  - weights@configurations.depth_var: depth_var
  - weights@configurations.depth_var_area: depth_var_area
  - weights@configurations.depth_var_area_shape: depth_var_area_shape
  - weights@configurations.depth_var_area_shape_border: depth_var_area_shape_border
  - weights@configurations.final: final
  - weights@configurations.final_occlusion_separation: final_occlusion_separation  # beyond the thesis
  - weights@configurations.final_metric_area: final_metric_area  # beyond the thesis
  - pick: default
  - trial: default
  - episodes: default
  - cell_shift: default
  - tune: default
  - report: default
  - _self_

# Configurations scored a second time without the pre-filter, every proposal a candidate
# (thesis Tables 3 and 5; by the same score stage).
without_prefilter: [final]

preview:
  n_frames: 4  # frames shown in the dataset preview image

output:  # what the score stage writes besides the metrics
  ranked_frame: null  # frame of the ranked-candidates view; null = the first frame
  top_k: 10  # candidates in the ranked view
