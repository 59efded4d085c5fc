# RGB-D captures as written by `python -m binpick.hardware.realsense` (intrinsics.json, color/, depth/, masks/):
#   dataset=capture dataset.root=/path/to/captures
# Masks annotated on point clouds (as the OSD captures' are) label only pixels with depth:
#   dataset=capture dataset.root=/path/to/osd_learn dataset.masks_on_depth_only=true
name: capture
format: capture
root: ???
scenes: []  # BOP scene ids only (conf/dataset/bop.yaml); this format has none
masks_on_depth_only: false  # true: the masks label only pixels with measured depth; metrics ignore the rest
models: ${dataset.root}  # the object models: none for captures (DVC tracks it for the trial stages)
