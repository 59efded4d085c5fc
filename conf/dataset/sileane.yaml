# A Siléane object folder (e.g. .../brick) or single-frame folder; give its path:
#   dataset=sileane dataset.root=/path/to/sileane/brick
name: sileane
format: sileane
root: ???
scenes: []  # BOP scene ids only (conf/dataset/bop.yaml); this format has none
masks_on_depth_only: false  # captures only (conf/dataset/capture.yaml)
models: ${dataset.root}  # the object model, mesh.ply, lies in the root (DVC tracks it for the trial stages)
