# D(z) = LBS(betas, joint rotations), the fixed SMAL skinning model stored in the dataset
# file (smal_model/), in the model's normalised coordinates (spec2shape.models.components.smal).
_target_: spec2shape.models.components.SMALDecoder
n_vertices: ${..n_vertices}
dim: ${..dim}
latent_dim: ${..latent_dim}
