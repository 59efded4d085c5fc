# The pipeline. Every stage reads its configuration from params.yaml (the composition of
# conf/config.yaml: DVC's Hydra integration writes it on `dvc exp run`, the `config` stage
# on `dvc repro` after an edit of conf/) and tracks the keys it reads as params. Code
# dependencies are the package folders a stage imports (a test checks them); every
# command runs through stages/py, the project's interpreter.
stages:
  config:
    cmd: stages/py stages/config.py
    deps:
      - stages/config.py
      - binpick/core
      - conf
    outs:
      - data/conf_composed.yaml:
          persist: true  # what conf/ composed to last time: how the stage tells an edit of conf/ from `-S`

  synth:
    cmd: stages/py stages/synth.py
    deps:
      - stages/synth.py
      - binpick/core
      - binpick/data
      - binpick/synth
    params:
      - synth
    outs:
      - ${synth.out_dir}

  preview:
    cmd: stages/py stages/preview.py
    deps:
      - stages/preview.py
      - binpick/core
      - binpick/data
      - binpick/report
      - ${dataset.root}
    params:
      - dataset
      - preview
    outs:
      - reports/${dataset.name}/dataset_preview.png
    metrics:
      - reports/${dataset.name}/dataset_summary.json

  masks:
    # persist: the per-frame cache survives reruns; frames whose content and proposer
    # configuration hash match are not recomputed (binpick/proposals/cache.py).
    cmd: stages/py stages/masks.py
    deps:
      - stages/masks.py
      - binpick/core
      - binpick/data
      - binpick/proposals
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
      - stages/proposal_quality.py
      - binpick/core
      - binpick/data
      - binpick/proposals
      - data/proposals/${dataset.name}/${proposals.backend}
      - ${dataset.root}
    params:
      - dataset
      - proposals
    outs:
      - reports/${dataset.name}/proposal_quality_${proposals.backend}_instances.csv
    metrics:
      - reports/${dataset.name}/proposal_quality_${proposals.backend}.json

  features:
    cmd: stages/py stages/features.py
    deps:
      - stages/features.py
      - binpick/core
      - binpick/data
      - binpick/proposals
      - binpick/scoring
      - data/proposals/${dataset.name}/${proposals.backend}
      - ${dataset.root}
    params:
      - dataset
      - proposals
    outs:
      - data/features/${dataset.name}/${proposals.backend}.parquet

  score:
    # One stage per weight configuration (`configurations` of params.yaml): editing one
    # configuration reruns its stage and the report.
    foreach: ${configurations}
    do:
      cmd: stages/py stages/score.py --configuration ${key}
      deps:
        - stages/score.py
        - binpick/core
        - binpick/proposals
        - binpick/scoring
        - data/features/${dataset.name}/${proposals.backend}.parquet
      params:
        - dataset
        - proposals
        - filter
        - area
        - output
        - configurations.${key}
      outs:
        - results/${dataset.name}/${proposals.backend}/${key}/per_frame.csv
        - results/${dataset.name}/${proposals.backend}/${key}/chosen_masks.csv
        - results/${dataset.name}/${proposals.backend}/${key}/ranked_candidates.csv
      metrics:
        - results/${dataset.name}/${proposals.backend}/${key}/metrics.json

  score_without_prefilter:
    # The configurations of `without_prefilter` scored again with every proposal a candidate
    # (thesis Tables 3 and 5): no `filter` params, so a threshold edit does not rerun them.
    foreach: ${without_prefilter}
    do:
      cmd: stages/py stages/score.py --configuration ${item} --without-prefilter
      deps:
        - stages/score.py
        - binpick/core
        - binpick/proposals
        - binpick/scoring
        - data/features/${dataset.name}/${proposals.backend}.parquet
      params:
        - dataset
        - proposals
        - area
        - output
        - configurations.${item}
      outs:
        - results/${dataset.name}/${proposals.backend}/without_prefilter/${item}/per_frame.csv
        - results/${dataset.name}/${proposals.backend}/without_prefilter/${item}/chosen_masks.csv
        - results/${dataset.name}/${proposals.backend}/without_prefilter/${item}/ranked_candidates.csv
      metrics:
        - results/${dataset.name}/${proposals.backend}/without_prefilter/${item}/metrics.json

  tune:
    # Weights tuned on folds of scenes, each fold's masks chosen with weights tuned on the others
    # (binpick/scoring/tuning.py), and the `tuned` configuration, tuned on every frame.
    cmd: stages/py stages/tune.py --cross-validate
    deps:
      - stages/tune.py
      - binpick/core
      - binpick/proposals
      - binpick/scoring
      - data/features/${dataset.name}/${proposals.backend}.parquet
    params:
      - dataset
      - proposals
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

  pick:
    # The pick pose of each frame's best and topmost mask under one configuration, and its
    # errors against the ground-truth object poses and mesh (binpick/picking/evaluation.py).
    foreach: ${configurations}
    do:
      cmd: stages/py stages/pick.py --configuration ${key}
      deps:
        - stages/pick.py
        - binpick/core
        - binpick/data
        - binpick/picking
        - binpick/proposals
        - binpick/scoring
        - results/${dataset.name}/${proposals.backend}/${key}/chosen_masks.csv
        - data/features/${dataset.name}/${proposals.backend}.parquet
        - data/proposals/${dataset.name}/${proposals.backend}
        - ${dataset.root}
        - ${dataset.models}  # the object mesh: BOP keeps it beside the split
      params:
        - dataset
        - proposals
        - pick.surface_tolerance_mm
        - pick.disc_radius_mm
        - pick.min_plane_points
      outs:
        - results/${dataset.name}/${proposals.backend}/${key}/pick_poses.csv
      metrics:
        - results/${dataset.name}/${proposals.backend}/${key}/pick_metrics.json

  trial:
    # A physics pick trial (pybullet) of each frame's best and topmost pick pose under one
    # configuration (binpick/trial/).
    foreach: ${configurations}
    do:
      cmd: stages/py stages/trial.py --configuration ${key}
      deps:
        - stages/trial.py
        - binpick/core
        - binpick/data
        - binpick/picking
        - binpick/proposals
        - binpick/report
        - binpick/scoring
        - binpick/synth
        - binpick/trial
        - results/${dataset.name}/${proposals.backend}/${key}/pick_poses.csv
        - ${dataset.root}
        - ${dataset.models}
      params:
        - dataset
        - synth
        - trial
      outs:
        - results/${dataset.name}/${proposals.backend}/${key}/trial.csv
        - reports/${dataset.name}/trial_lifts_${key}.png
      metrics:
        - results/${dataset.name}/${proposals.backend}/${key}/trial_metrics.json

  trial_oracle:
    # The ceiling: per frame the most visible, topmost ground-truth object at its own pick pose.
    cmd: stages/py stages/trial.py --oracle
    deps:
      - stages/trial.py
      - binpick/core
      - binpick/data
      - binpick/picking
      - binpick/proposals
      - binpick/report
      - binpick/scoring
      - binpick/synth
      - binpick/trial
      - ${dataset.root}
      - ${dataset.models}
    params:
      - dataset
      - synth
      - trial
      - pick.surface_tolerance_mm
      - pick.disc_radius_mm
      - pick.min_plane_points
    outs:
      - results/${dataset.name}/oracle/trial.csv
    metrics:
      - results/${dataset.name}/oracle/trial_metrics.json

  episodes:
    # Bin-clearing episodes on the generator's scenes (binpick/trial/episodes.py): propose,
    # score, pick, lift, let the rest settle, render again, until the bin is empty.
    foreach: ${episodes.configurations}
    do:
      cmd: stages/py stages/episodes.py --configuration ${item}
      deps:
        - stages/episodes.py
        - binpick/core
        - binpick/data
        - binpick/picking
        - binpick/proposals
        - binpick/scoring
        - binpick/synth
        - binpick/trial
        - models  # a SAM backend's checkpoint: the episodes propose live
      params:
        - synth
        - proposals
        - filter
        - area
        - pick
        - trial
        - episodes.scenes
        - episodes.attempts_per_object
        - configurations.${item}
      outs:
        - results/bin_clearing/${proposals.backend}/${item}/attempts.csv
        - results/bin_clearing/${proposals.backend}/${item}/episodes.csv
      metrics:
        - results/bin_clearing/${proposals.backend}/${item}/episode_metrics.json

  report:
    cmd: stages/py stages/report.py
    deps:
      - stages/report.py
      - binpick/core
      - binpick/data
      - binpick/picking
      - binpick/proposals
      - binpick/report
      - binpick/scoring
      - binpick/trial
      - results/${dataset.name}/${proposals.backend}
      - results/${dataset.name}/oracle/trial.csv
      - results/bin_clearing/${proposals.backend}
      - reports/${dataset.name}/proposal_quality_${proposals.backend}_instances.csv
      - data/proposals/${dataset.name}/${proposals.backend}
      - ${dataset.root}
    params:
      - dataset
      - proposals
      - filter  # Table 5 and the report's text name the pre-filter
      - report
      - output
      - configurations
      - without_prefilter
      - episodes
      - tune.baseline
    outs:
      - reports/${dataset.name}/table11.md
      - reports/${dataset.name}/table11.tex
      - reports/${dataset.name}/table1.md
      - reports/${dataset.name}/table1.tex
      - reports/${dataset.name}/table1.csv
      - reports/${dataset.name}/table2.md
      - reports/${dataset.name}/table2.tex
      - reports/${dataset.name}/table2.csv
      - reports/${dataset.name}/table3.md
      - reports/${dataset.name}/table3.tex
      - reports/${dataset.name}/table3.csv
      - reports/${dataset.name}/table4.md
      - reports/${dataset.name}/table4.tex
      - reports/${dataset.name}/table4.csv
      - reports/${dataset.name}/table5.md
      - reports/${dataset.name}/table5.tex
      - reports/${dataset.name}/table5.csv
      - reports/${dataset.name}/thesis_comparison.md
      - reports/${dataset.name}/thesis_comparison.csv
      - reports/${dataset.name}/bin_clearing.md
      - reports/${dataset.name}/bin_clearing.tex
      - reports/${dataset.name}/bin_clearing.csv
      - reports/${dataset.name}/tuning.md
      - reports/${dataset.name}/tuning.tex
      - reports/${dataset.name}/tuning.csv
      - reports/${dataset.name}/per_frame.csv
      - reports/${dataset.name}/border_distance.csv
      - reports/${dataset.name}/figures
      - reports/${dataset.name}/README.md
      - reports/${dataset.name}/report_summary.json
    plots:
      - reports/${dataset.name}/table11.csv:
          template: bar_horizontal
          x: f1
          y: configuration
          title: Mean F1 of the chosen mask per configuration
