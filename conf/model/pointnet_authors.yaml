# The authors' parametrisation and optimiser of the PointNet model (their TF/Keras script
# train_pointnet.py): raw points in metres into E and out of D, ρ's raw linear output in m⁻²
# (the objective's unit; converted to the dataset's unit only by latent_to_spectrum), Keras
# batch norm (momentum 0.99 ⇒ torch 0.01, epsilon 1e-3) in the per-point layers and in π and
# ρ; Glorot-uniform weights, zero biases; Keras' Adam (ε̂ = 1e-7 on the biased √v,
# spec2shape.models.optim.KerasAdam). Their batch reduction: the Chamfer term is a batch mean
# and the spectral terms are summed over the batch — loss_reduction=authors already does
# this (α·B), so batch_reduction=sum is stated here for clarity and changes nothing for
# Chamfer. Not replicated: Keras batch norm's biased moving variance (torch: unbiased).
# Otherwise as model=pointnet (unsquared Chamfer, the authors' reduction).
#   python src/train.py experiment=ict_pointnet model=pointnet_authors
defaults:
  - pointnet
  - _self_

shape_normalization: unit
standardize_spectrum: false
rho_output_unit: objective
batch_reduction: sum

optimizer:
  _target_: spec2shape.models.optim.KerasAdam
  eps: 1.0e-7

encoder:
  bn_momentum: 0.01
  bn_eps: 1.0e-3
pi:
  bn_momentum: 0.01
  bn_eps: 1.0e-3
rho:
  bn_momentum: 0.01
  bn_eps: 1.0e-3
