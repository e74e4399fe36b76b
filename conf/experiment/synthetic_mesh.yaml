# @package _global_
# Synthetic tubes (style changes the spectrum, pose barely), mesh MLP; a few minutes on 2 cores.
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
  optimizer:
    lr: 1.0e-4

trainer:
  max_epochs: 200
