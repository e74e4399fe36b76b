# @package _global_
# ICT-FaceKit point clouds, PointNet + unsquared Chamfer: the paper's setting for Fig. 11,
# ≈20 % of the vertices (404 of the 2,020-vertex template), a fresh subset every epoch.
# python src/train.py experiment=ict_pointnet
defaults:
  - override /data: ict_face
  - override /model: pointnet

task_name: ict_pointnet
seed: 1234

data:
  mode: points
  batch_size: 16
  points_from: vertices
  n_points: 0.2   # ≈20 % of the vertices (404 of 2,020), as the paper
  resample_points: true

model:
  alpha: 1.0e-4
  optimizer:
    lr: 1.0e-4

trainer:
  max_epochs: 300
