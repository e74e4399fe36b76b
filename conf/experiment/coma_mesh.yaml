# @package _global_
# Paper: COMA (noeye, every 10th frame, one unseen subject), mesh MLP autoencoder. Epochs: 2010, as in the authors' train_dense.py.
# python src/train.py experiment=coma_mesh
defaults:
  - override /data: coma
  - override /model: mesh_mlp

task_name: coma_mesh
seed: 1234

data:
  mode: mesh
  batch_size: 16

model:
  alpha: 1.0e-4
  # the optimizer is the model preset's (mesh_mlp: Adam, lr 1e-4, the paper's)

trainer:
  max_epochs: 2010
