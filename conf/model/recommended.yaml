# The project's recommended model (ours, not the paper's; issue 32): the paper's structure
# E, D, π, ρ with a fixed PCA latent (E = projection, D = the training PCA basis) and
#   π(λ) = ridge map of t(λ) + β · MLP residual
# (spec2shape.models.components.ridge_map): the ridge part is fitted in closed form when
# training starts, its weight chosen by leave-one-identity-out CV (random folds when the data
# has no identity labels); t = λ^{-1/2}; the residual starts at zero and its blend β is chosen
# on the validation split. Chosen by the ablations of docs/recommended.md.
#   python src/train.py model=recommended
#   python src/train.py experiment=ict_coma_mesh data=ict_coma_folds data.fold=3 model=recommended
defaults:
  - pca
  - override spectral_map@pi: ridge_residual
  - _self_

# E and D are fixed, so the loss's only trainable parts are π's residual (ℓ_π) and ρ (ℓ_ρ):
# α scales all of it and with Adam matters only through ε, which is set small for that reason.
optimizer:
  lr: 1.0e-3
  eps: 1.0e-12
