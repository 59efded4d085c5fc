# The pipeline. Every stage reads its configuration from params.yaml (the composition of
# conf/config.yaml: DVC's Hydra integration writes it on `dvc exp run`, the `config` stage on
# `dvc repro` after an edit of conf/) and tracks the keys it reads as params, or the earlier
# stage's output that records them: the proposer settings through the proposal cache and the
# features table (each records the proposer and its hash), the `synth` settings through the
# dataset's generator.json, the weight configurations through the score stage's
# configurations.json. A stage's code dependency is `data/code/<script>.json`, the modules its
# script imports with their hashes, which the `config` stage writes (a test keeps them equal to
# the import closure), so every stage comes after `config` in the DAG. The stages of a step
# (score, trial) serve every weight configuration in one process, one folder per
# configuration, and the score stage runs everything that reads the weights (the episodes and
# the cell shift too), so that a weight edit runs `config`, `score` and `report` (and `trial`,
# the chosen masks' poses and trials, where the chosen masks changed); poses and physics are
# computed once (binpick/core/memo.py).
# Every command runs through stages/py, the project's interpreter.
stages:
  config:
    cmd: stages/py stages/config.py
    deps:
      - conf
      - binpick
      - stages
    outs:
      - data/conf_composed.yaml:
          persist: true  # what conf/ composed to last time: how the stage tells an edit of conf/ from `-S`
      - data/code

  synth:
    cmd: stages/py stages/synth.py
    deps:
      - data/code/synth.json
    params:
      - synth
    outs:
      - ${synth.out_dir}

  preview:
    cmd: stages/py stages/preview.py
    deps:
      - data/code/preview.json
      - ${dataset.root}
    params:
      - dataset
      - preview
    outs:
      - reports/${dataset.name}/dataset_preview.png:
          cache: false
    metrics:
      - reports/${dataset.name}/dataset_summary.json:
          cache: false

  masks:
    # persist: the per-frame cache survives reruns; frames whose content and proposer
    # configuration hash match are not recomputed (binpick/proposals/cache.py).
    cmd: stages/py stages/masks.py
    deps:
      - data/code/masks.json
      - ${dataset.root}
      - models  # checkpoints (proposals.checkpoint must lie in it)
    params:
      - dataset
      - proposals
    outs:
      - data/proposals/${dataset.name}/${proposals.backend}:
          persist: true

  proposal_quality:
    cmd: stages/py stages/proposal_quality.py
    deps:
      - data/code/proposal_quality.json
      - data/proposals/${dataset.name}/${proposals.backend}
      - ${dataset.root}
    params:
      - dataset
    outs:
      - reports/${dataset.name}/proposal_quality_${proposals.backend}_instances.csv:
          cache: false
    metrics:
      - reports/${dataset.name}/proposal_quality_${proposals.backend}.json:
          cache: false

  features:
    cmd: stages/py stages/features.py
    deps:
      - data/code/features.json
      - data/proposals/${dataset.name}/${proposals.backend}
      - ${dataset.root}
    params:
      - dataset
      - proposals
    outs:
      - data/features/${dataset.name}/${proposals.backend}.parquet

  score:
    # Every weight configuration (`configurations`), and those of `without_prefilter` again with
    # every proposal a candidate (thesis Tables 3 and 5); then everything else that reads the
    # weights, in the same process: the bin-clearing episodes of `episodes.configurations` on the
    # generator's scenes (binpick/trial/episodes.py: propose, score, pick, lift, let the rest
    # settle, render again, until the bin is empty) and the cell shift (binpick/shift/cells.py:
    # every configuration and the tuned weights in the cells of conf/cell_shift/default.yaml).
    cmd: stages/py stages/score.py --pipeline
    deps:
      - data/code/score.json
      - data/features/${dataset.name}/${proposals.backend}.parquet
      - results/${dataset.name}/${proposals.backend}/tuned/weights.yaml  # the cell shift's `tuned` row
      - ${synth.out_dir}/generator.json  # the generator's settings, as the synth stage wrote them
      - models  # a SAM backend's checkpoint: the episodes and the cell shift propose live
    params:
      - dataset
      - filter
      - area
      - output
      - configurations
      - without_prefilter
      - proposals
      - pick
      - trial
      - episodes
      - cell_shift
    outs:
      - results/${dataset.name}/${proposals.backend}/score
      - results/${dataset.name}/${proposals.backend}/chosen
      - results/bin_clearing/${proposals.backend}
      - results/cell_shift/${proposals.backend}/frames.csv
    metrics:
      - results/${dataset.name}/${proposals.backend}/metrics/score
      - results/bin_clearing/metrics/${proposals.backend}
      - results/cell_shift/metrics/${proposals.backend}.json

  tune:
    # Weights tuned on folds of scenes, each fold's masks chosen with weights tuned on the others
    # (binpick/scoring/tuning.py), and the `tuned` configuration, tuned on every frame.
    cmd: stages/py stages/tune.py --cross-validate
    deps:
      - data/code/tune.json
      - data/features/${dataset.name}/${proposals.backend}.parquet
    params:
      - dataset
      - filter
      - area
      - tune.folds
      - tune.trials_per_fold
      - tune.seed
      - tune.pickable_share
      - tune.fixed_weight
      - tune.max_weight
    outs:
      - results/${dataset.name}/${proposals.backend}/tuned/weights.yaml
      - results/${dataset.name}/${proposals.backend}/tuned/folds.json
      - results/${dataset.name}/${proposals.backend}/tuned/per_frame.csv
    metrics:
      - results/${dataset.name}/${proposals.backend}/tuned/metrics.json

  trial:
    # The pick pose of each frame's best and topmost mask under every configuration the score
    # stage scored, with its errors against the ground-truth object poses and mesh
    # (binpick/picking/evaluation.py); then a physics pick trial (pybullet) of each pose
    # (binpick/trial/). It reads no weights: a weight edit that keeps the chosen masks leaves
    # its inputs as they were.
    cmd: stages/py stages/trial.py
    deps:
      - data/code/trial.json
      - results/${dataset.name}/${proposals.backend}/chosen
      - data/features/${dataset.name}/${proposals.backend}.parquet
      - data/proposals/${dataset.name}/${proposals.backend}
      - ${dataset.root}
      - ${dataset.models}  # the object mesh: BOP keeps it beside the split
      - ${synth.out_dir}/generator.json  # the generator's bin: the `synth` settings it wrote the scenes with
    params:
      - dataset
      - pick.surface_tolerance_mm
      - pick.disc_radius_mm
      - pick.min_plane_points
      - trial
    outs:
      - results/${dataset.name}/${proposals.backend}/pick
      - results/${dataset.name}/${proposals.backend}/trial
      - reports/${dataset.name}/trial_lifts:
          cache: false
    metrics:
      - results/${dataset.name}/${proposals.backend}/metrics/pick
      - results/${dataset.name}/${proposals.backend}/metrics/trial

  trial_oracle:
    # The ceiling: per frame the most visible, topmost ground-truth object at its own pick pose.
    cmd: stages/py stages/trial.py --oracle
    deps:
      - data/code/trial.json
      - ${dataset.root}
      - ${dataset.models}
      - ${synth.out_dir}/generator.json
    params:
      - dataset
      - trial
      - pick.surface_tolerance_mm
      - pick.disc_radius_mm
      - pick.min_plane_points
    outs:
      - results/${dataset.name}/oracle/trial.csv
    metrics:
      - results/${dataset.name}/oracle/trial_metrics.json

  report:
    cmd: stages/py stages/report.py
    deps:
      - data/code/report.json
      - results/cell_shift/${proposals.backend}/frames.csv
      - results/${dataset.name}/${proposals.backend}
      - results/${dataset.name}/oracle/trial.csv
      - results/bin_clearing/metrics/${proposals.backend}
      - reports/${dataset.name}/proposal_quality_${proposals.backend}_instances.csv
      - data/proposals/${dataset.name}/${proposals.backend}
      - ${dataset.root}
    params:
      - dataset
      - filter  # Table 5 and the report's text name the pre-filter
      - report
      - output
      - without_prefilter
      - episodes
      - tune.baseline
      - cell_shift.scenes
    # Everything under reports/ is `cache: false`: git holds it, so the report, its tables and
    # figures read on a fresh clone and in a repository browser before anything runs.
    outs:
      - reports/${dataset.name}/tables:
          cache: false
      - reports/${dataset.name}/figures:
          cache: false
      - reports/${dataset.name}/README.md:
          cache: false
    metrics:
      - reports/${dataset.name}/report_summary.json:
          cache: false

plots:
  - reports/${dataset.name}/tables/table11.csv:
      template: bar_horizontal
      x: f1
      y: configuration
      title: Mean F1 of the chosen mask per configuration
