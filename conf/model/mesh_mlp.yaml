# Mesh autoencoder (meshes in correspondence) with π/ρ latent–spectrum maps (Marin et al. 2020).
defaults:
  - encoder: mlp
  - decoder: mlp
  - spectral_map@pi: mlp
  - spectral_map@rho: mlp
  - _self_

_target_: spec2shape.models.spectral_ae.SpectralAutoencoder
_recursive_: false  # the model instantiates its sub-networks (kept as plain configs in hparams)
k: 30               # eigenvalues λ1..λk (data.k follows this value)
latent_dim: ${.k}   # paper: 30 = k
n_vertices: ???     # filled in by spec2shape.training.train from the datamodule
dim: ???            # idem (3, or 2 for planar data)
alpha: 1.0e-4       # weight of ℓ_λ
use_rho: true       # false = the paper's "without ρ" ablation
weight_l2: 0.0      # L2 kernel penalty (see SpectralAutoencoder docstring for the default)
recon: mse
# Reduction of the terms: authors = what the authors' code trains (Σ over vertices of the
# xyz-mean squared error; spectral terms as MSE over k and over the latent); mean = the
# printed Eqs. 3-5 (mean over vertices). See the SpectralAutoencoder docstring.
loss_reduction: authors
objective_unit: m       # the objective's length unit (the data's unit comes from the file)
chamfer_squared: false  # recon=chamfer: the authors' unsquared nearest-neighbour distances
standardize_spectrum: true  # ρ predicts standardised eigenvalues (false: raw, the authors')
rho_output_unit: objective  # raw ρ (standardize_spectrum=false) outputs 1/objective_unit² (m⁻²)
batch_reduction: mean   # per-shape terms averaged over the batch (sum: the authors' loop)
grad_norm_every: 50     # log train/grad_encoder/{recon,pi,rho} every N steps (0: never)
detach_latent: false
shape_normalization: vertex  # E sees (X - mean shape) / RMS; D the inverse (unit: raw metres)

pi:
  in_features: ${..k}
  out_features: ${..latent_dim}
rho:
  in_features: ${..latent_dim}
  out_features: ${..k}

optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 1.0e-4
  fused: true  # one kernel for the whole update: ~2x faster steps on CPU (torch >= 2.4)
scheduler: null
