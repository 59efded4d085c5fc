# RGB-D captures as written by `python -m binpick.data.realsense` (intrinsics.json, color/, depth/, masks/):
#   dataset=capture dataset.root=/path/to/captures
name: capture
format: capture
root: ???
