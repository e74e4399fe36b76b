# @package _global_
# Paper: SMAL point clouds, PointNet + Chamfer. Epochs not stated in the paper; we use the COMA PointNet count (3000).
# python src/train.py experiment=smal_pointnet
defaults:
  - override /data: smal
  - override /model: pointnet

task_name: smal_pointnet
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
