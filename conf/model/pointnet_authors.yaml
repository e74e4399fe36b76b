# The authors' parametrisation of the PointNet model (their TF/Keras scripts): raw points in
# metres into E and out of D, ρ's raw linear output, Keras batch norm (momentum 0.99 ⇒ torch
# 0.01, epsilon 1e-3) in the per-point layers and in π and ρ; Glorot-uniform weights, zero
# biases. Otherwise as model=pointnet (unsquared Chamfer, the authors' reduction).
#   python src/train.py experiment=ict_pointnet model=pointnet_authors
defaults:
  - pointnet
  - _self_

shape_normalization: unit
standardize_spectrum: false

encoder:
  bn_momentum: 0.01
  bn_eps: 1.0e-3
pi:
  bn_momentum: 0.01
  bn_eps: 1.0e-3
rho:
  bn_momentum: 0.01
  bn_eps: 1.0e-3
