# @package _global_
# Paper: SMAL animals (5 families), mesh MLP. The paper does not state SMAL epochs; we use the COMA mesh count (2010).
# python src/train.py experiment=smal_mesh
defaults:
  - override /data: smal
  - override /model: mesh_mlp

task_name: smal_mesh
seed: 1234

data:
  mode: mesh
  batch_size: 16

model:
  alpha: 1.0e-4
  # the optimizer is the model preset's (mesh_mlp: Adam, lr 1e-4, the paper's)

trainer:
  max_epochs: 2010
