# @package _global_
# ICT-FaceKit in COMA's protocol (data=ict_coma: 11 training subjects, one unseen test
# subject, expression sequences), mesh MLP, the earlier ICT tables' budget of 100 epochs.
# α is rescaled to COMA's balance of the terms (docs/results/ict_coma/README.md): the authors'
# reduction sums ℓ_X over the n vertices and ℓ_ρ grows as λ², so
#   α = 1e-4 · (n / 3,931) · (λ30_COMA / λ30)² = 1e-4 · (2,034 / 3,931) · (2,020 / 3,629)²
#     = 1.60e-5   (λ30 = 3,629 m⁻², the training mean; COMA's 2,020 m⁻² from issue 20).
# python src/train.py experiment=ict_coma_mesh [model=mesh_mlp_authors] [model.use_rho=false]
defaults:
  - override /data: ict_coma
  - override /model: mesh_mlp

task_name: ict_coma_mesh
seed: 1234

data:
  mode: mesh
  batch_size: 16

model:
  alpha: 1.6e-5
  # the optimizer is the model preset's (mesh_mlp: Adam, lr 1e-4, the paper's)

trainer:
  max_epochs: 100
