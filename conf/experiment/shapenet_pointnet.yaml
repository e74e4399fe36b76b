# @package _global_
# Paper: ShapeNet watertight (airplane, watercraft, display, chair), 500 surface points, PointNet + Chamfer. Epochs not stated; we use the COMA PointNet count (3000).
# python src/train.py experiment=shapenet_pointnet
defaults:
  - override /data: shapenet_wt
  - override /model: pointnet

task_name: shapenet_pointnet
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
