# @package _global_
# The synthetic default (straight tubes, data=synthetic), mesh MLP for 200 epochs (the main job
# trains 100); about 6 CPU-minutes. Bent tubes: add data=synthetic_articulated.
# python src/train.py experiment=synthetic_mesh
defaults:
  - override /data: synthetic
  - override /model: mesh_mlp

task_name: synthetic_mesh
seed: 1234

data:
  mode: mesh
  batch_size: 16

model:
  alpha: 1.0e-4
  # the optimizer is the model preset's (mesh_mlp: Adam, lr 1e-4, the paper's)

trainer:
  max_epochs: 200
