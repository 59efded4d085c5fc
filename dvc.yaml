vars:
  - conf/report/default.yaml:configurations

stages:
  synth:
    cmd: python stages/synth.py
    deps:
      - stages/synth.py
      - binpick/synth.py
      - binpick/sileane.py
      - binpick/mesh.py
      - binpick/images.py
    params:
      - conf/synth/default.yaml:
    outs:
      - data/synthetic_bricks

  preview:
    cmd: python stages/preview.py dataset=${dataset.name} dataset.root=${dataset.root}
    deps:
      - stages/preview.py
      - binpick/preview.py
      - binpick/datasets.py
      - binpick/sileane.py
      - binpick/capture.py
      - binpick/images.py
      - ${dataset.root}
    params:
      - dataset
      - conf/dataset/${dataset.name}.yaml:
    outs:
      - reports/${dataset.name}/dataset_preview.png
    metrics:
      - reports/${dataset.name}/dataset_summary.json

  masks:
    # persist: the per-frame cache survives reruns; frames whose content and proposer
    # configuration hash match are not recomputed (binpick/proposal_cache.py).
    cmd: python stages/masks.py dataset=${dataset.name} dataset.root=${dataset.root} proposals=${proposals}
    deps:
      - stages/masks.py
      - binpick/proposals.py
      - binpick/proposal_cache.py
      - binpick/records.py
      - binpick/geometric.py
      - binpick/sam_proposers.py
      - binpick/depth.py
      - ${dataset.root}
    params:
      - dataset
      - proposals
      - conf/proposals/${proposals}.yaml:
    outs:
      - data/proposals/${dataset.name}/${proposals}:
          persist: true
      - data/proposals/${dataset.name}/${proposals}_run.json

  proposal_quality:
    cmd: python stages/proposal_quality.py dataset=${dataset.name} dataset.root=${dataset.root} proposals=${proposals}
    deps:
      - stages/proposal_quality.py
      - binpick/proposal_quality.py
      - binpick/evaluation.py
      - data/proposals/${dataset.name}/${proposals}
      - ${dataset.root}
    params:
      - dataset
      - proposals
      - conf/proposals/${proposals}.yaml:
    outs:
      - reports/${dataset.name}/proposal_quality_${proposals}_instances.csv
    metrics:
      - reports/${dataset.name}/proposal_quality_${proposals}.json

  features:
    cmd: python stages/features.py dataset=${dataset.name} dataset.root=${dataset.root} proposals=${proposals}
    deps:
      - stages/features.py
      - binpick/features.py
      - binpick/depth.py
      - binpick/evaluation.py
      - data/proposals/${dataset.name}/${proposals}
      - ${dataset.root}
    params:
      - dataset
      - proposals
      - conf/proposals/${proposals}.yaml:
    outs:
      - data/features/${dataset.name}/${proposals}.parquet

  score:
    # One stage per weight configuration: editing conf/weights/<name>.yaml reruns that one.
    foreach: ${configurations}  # conf/report/default.yaml
    do:
      cmd: >-
        python stages/score.py weights=${item} dataset=${dataset.name} dataset.root=${dataset.root}
        proposals=${proposals} hydra.run.dir=results/${dataset.name}/${proposals}/${item} hydra.output_subdir=null
      deps:
        - stages/score.py
        - binpick/scoring.py
        - data/features/${dataset.name}/${proposals}.parquet
      params:
        - conf/weights/${item}.yaml:
        - conf/filter/sam_confidence.yaml:
        - conf/area/range.yaml:
        - conf/proposals/${proposals}.yaml:
      outs:
        - results/${dataset.name}/${proposals}/${item}/per_frame.csv
        - results/${dataset.name}/${proposals}/${item}/ranked_candidates.csv
      metrics:
        - results/${dataset.name}/${proposals}/${item}/metrics.json

  report:
    cmd: python stages/report.py dataset=${dataset.name} dataset.root=${dataset.root} proposals=${proposals}
    deps:
      - stages/report.py
      - binpick/report.py
      - binpick/figures.py
      - results/${dataset.name}/${proposals}
      - reports/${dataset.name}/proposal_quality_${proposals}_instances.csv
      - data/proposals/${dataset.name}/${proposals}
      - ${dataset.root}
    params:
      - conf/report/default.yaml:
    outs:
      - reports/${dataset.name}/table11.md
      - reports/${dataset.name}/table11.tex
      - reports/${dataset.name}/table1.md
      - reports/${dataset.name}/table1.tex
      - reports/${dataset.name}/table1.csv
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
