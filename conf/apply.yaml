# Applications entry point: python src/apply.py app=<name> ckpt_path=<run>/checkpoints/<x>.ckpt
#   app.<option>=... (see conf/app/<name>.yaml). Inputs: mesh files of any connectivity
#   (obj/ply/off/stl, .gz), point clouds (ply/xyz/npy), eigenvalue files (.npy/.txt) or
#   test:<i> (the i-th test shape of the run's dataset). docs/applications.md
# Outputs (PLY, PNG panels, spectra plot, numbers.json) go to outputs/apply/runs/<time>/.
defaults:
  - app: shape_from_spectrum
  - paths: default
  - hydra: default
  - _self_

task_name: apply
ckpt_path: null  # <run>/checkpoints/<name>.ckpt
# Or a shipped model instead of a checkpoint (spec2shape.runs.pretrained): ict_face | synthetic
pretrained: null
# The run's dataset is read from its .hydra/config.yaml; data.path=<file>.h5 overrides it
# (a moved dataset). The old spelling data_path= is refused with the new one in the message.
data:
  path: null
data_path: null
num_threads: 1

hydra:
  job:
    name: apply   # the log file apply.log
