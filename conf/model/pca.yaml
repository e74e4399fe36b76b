# Parametric latent space (Marin et al., IJCV 2021): PCA of the training shapes as a fixed
# linear decoder, E = projection; π/ρ connect the spectrum to the PCA coefficients.
# Meshes in correspondence (any mesh-mode dataset). latent_dim = number of components.
#   python src/train.py model=pca [model.latent_dim=60]
#   python src/train.py experiment=ict_mesh model=pca
defaults:
  - mesh_mlp
  - override encoder: linear
  - override decoder: linear
  - _self_

latent_dim: ${.k}   # PCA components (at most the number of training shapes)
decoder:
  basis: pca
