# Parametric latent space (Marin et al., IJCV 2021): the dataset's own generative linear
# model as the fixed decoder — for ICT-FaceKit the identity + expression blendshapes, the
# latent = their coefficients (factors/identity_weights, factors/expression_weights), which
# E recovers exactly for every prepared shape, so π is supervised on the true coefficients.
# Needs a file prepared by data_prep/ict_facekit.py that stores linear_model/.
#   python src/train.py experiment=ict_mesh model=ict_basis
defaults:
  - mesh_mlp
  - override encoder: linear
  - override decoder: linear
  - _self_

latent_dim: null    # null = the stored model's number of coefficients, read from the data
decoder:
  basis: stored
