# The authors' parametrisation of the mesh model (their TF/Keras training scripts): raw
# coordinates in metres into E and out of D (no shape statistics), ρ's raw linear output
# (no eigenvalue standardisation), Keras batch norm in π and ρ (Keras momentum 0.99 ⇒ torch
# momentum 0.01, epsilon 1e-3); Glorot-uniform weights and zero biases (as every preset).
# The objective is mesh_mlp's (the authors' reduction, metres).
#   python src/train.py experiment=ict_coma_mesh model=mesh_mlp_authors
defaults:
  - mesh_mlp
  - _self_

shape_normalization: unit   # E sees X in objective_unit (m); D outputs metres
standardize_spectrum: false # ρ outputs the eigenvalues (m⁻²) directly

pi:
  bn_momentum: 0.01
  bn_eps: 1.0e-3
rho:
  bn_momentum: 0.01
  bn_eps: 1.0e-3
