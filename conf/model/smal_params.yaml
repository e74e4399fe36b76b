# Parametric latent space (Marin et al., IJCV 2021): the SMAL model as the fixed decoder, the
# latent = its parameters z = [betas (b), joint axis-angle rotations (3 J, root included)],
# i.e. factors/betas and factors/pose of the prepared file (b + 3J = 41 + 99 for SMAL).
# E gives every prepared shape its stored parameters (checked by decoding) and fits the
# others (Levenberg-Marquardt), so π is supervised on the true parameters; only π, ρ train.
# Needs a file prepared by data_prep/smal.py that stores smal_model/ (re-running the same
# command adds it to an older file).
#   python src/train.py experiment=smal_mesh model=smal_params
defaults:
  - mesh_mlp
  - override encoder: smal
  - override decoder: smal
  - _self_

latent_dim: null    # null = b + 3J of the stored model, read from the data
