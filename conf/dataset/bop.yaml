# A split folder of a BOP dataset (bop.felk.cvut.cz: IC-BIN, ITODD, T-LESS, YCB-V, HOPE, ...):
# <dataset>/<split>/<scene id, 6 digits>/scene_camera.json, scene_gt.json, ..., the meshes in
# <dataset>/models/ (binpick/data/bop.py). Give the split folder, and optionally the scenes:
#   dataset=bop dataset.root=/path/to/icbin/test
#   dataset=bop dataset.root=/path/to/icbin/test dataset.scenes=[1,3]
# The generator writes one with synth.format=bop: dataset.root=<synth.out_dir>/test.
name: bop
format: bop
root: ???
scenes: []  # BOP scene ids (the folder names as numbers) to read; [] = every scene of the split
masks_on_depth_only: false  # captures only (conf/dataset/capture.yaml)
models: ${dataset.root}/../models  # the meshes, beside the split (BOP's layout) (DVC tracks it for the trial stages)
