# The authors' parametrisation and optimiser of the mesh model (their TF/Keras training
# script train_dense.py): raw coordinates in metres into E and out of D (no shape statistics),
# ρ's raw linear output in m⁻² (no eigenvalue standardisation; the objective's unit, converted
# to the dataset's unit only by latent_to_spectrum / spectrum_from_shape, so cm and m files
# train the same network), Keras batch norm in π and ρ (Keras momentum 0.99 ⇒ torch momentum
# 0.01, epsilon 1e-3), Glorot-uniform weights and zero biases (as every preset), the loss
# summed over the batch (their GradientTape differentiates the per-sample loss tensors'
# sum), and Keras' Adam (ε̂ = 1e-7 added to the biased √v: spec2shape.models.optim.KerasAdam).
# Not replicated: Keras batch norm updates its moving variance with the biased batch variance
# (torch: unbiased, ×B/(B−1) = 16/15 at batch 16); it affects only the eval-mode statistics.
# The objective is mesh_mlp's (the authors' reduction, metres).
#   python src/train.py experiment=ict_coma_mesh model=mesh_mlp_authors
defaults:
  - mesh_mlp
  - _self_

shape_normalization: unit   # E sees X in objective_unit (m); D outputs metres
standardize_spectrum: false # ρ's last layer outputs the eigenvalues in m⁻² directly
rho_output_unit: objective  # (the default; "data" only for checkpoints from before it existed)
batch_reduction: sum        # ℓ summed over the batch, as their GradientTape loop

optimizer:
  _target_: spec2shape.models.optim.KerasAdam
  eps: 1.0e-7               # Keras' default ε̂ (torch's Adam: 1e-8, added after bias correction)

pi:
  bn_momentum: 0.01
  bn_eps: 1.0e-3
rho:
  bn_momentum: 0.01
  bn_eps: 1.0e-3
