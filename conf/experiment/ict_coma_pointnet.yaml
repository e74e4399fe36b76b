# @package _global_
# ICT-FaceKit point clouds in COMA's protocol (data=ict_coma: 11 training subjects, one unseen
# test subject), PointNet + unsquared Chamfer, as the authors' COMA point-cloud experiment:
# a fixed ≈20 % vertex subset (the file's point_index, 407 of the 2,034 template vertices,
# the same for every shape, as their PI_coma.mat: 786 of 3,931). The evaluation callbacks run
# at the end: Table 1 on clouds (NN clouds drawn independently of the test clouds, and the
# sampling floor: Chamfer between two independent samplings of the same shape) and the
# spectrum-from-point-cloud curves of Fig. 11 on the unseen subject.
# α at COMA's balance as experiment=ict_coma_mesh, with the point count for n:
#   α = 1e-4 · (407 / 786) · (2,020 / 3,629)² = 1.60e-5.
# Epochs: 100, the mesh table's budget (the authors: 3,000).
# python src/train.py experiment=ict_coma_pointnet [model=pointnet_authors] [model.use_rho=false]
defaults:
  - override /data: ict_coma
  - override /model: pointnet
  - override /callbacks: [default, evaluation]

task_name: ict_coma_pointnet
seed: 1234

data:
  mode: points
  batch_size: 16

model:
  alpha: 1.6e-5
  optimizer:
    lr: 1.0e-4

trainer:
  max_epochs: 100
