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
