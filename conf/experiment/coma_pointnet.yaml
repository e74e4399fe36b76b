# @package _global_
# Paper: COMA point clouds (fixed vertex subset, the authors' PI_coma.mat), PointNet + Chamfer. Epochs: 3000, as in the authors' train_pointnet.py.
# python src/train.py experiment=coma_pointnet
defaults:
  - override /data: coma
  - override /model: pointnet

task_name: coma_pointnet
seed: 1234

data:
  mode: points
  batch_size: 16

model:
  alpha: 1.0e-4
  optimizer:
    lr: 1.0e-4

trainer:
  max_epochs: 3000
