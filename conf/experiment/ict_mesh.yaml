# @package _global_
# ICT-FaceKit faces (COMA stand-in, unseen identities in test), mesh MLP.
# Epochs: 1000 (~1 s each on one CPU thread here: 400 training shapes of 2,020 vertices).
# python src/train.py experiment=ict_mesh
defaults:
  - override /data: ict_face
  - override /model: mesh_mlp

task_name: ict_mesh
seed: 1234

data:
  mode: mesh
  batch_size: 16

model:
  alpha: 1.0e-4
  # the optimizer is the model preset's (mesh_mlp: Adam, lr 1e-4, the paper's)

trainer:
  max_epochs: 1000
