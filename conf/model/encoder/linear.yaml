# E(x) = least-squares coefficients in the linear decoder's basis (fitted with it; no weights).
_target_: spec2shape.models.components.LinearEncoder
n_vertices: ${..n_vertices}
dim: ${..dim}
latent_dim: ${..latent_dim}
basis: ${..decoder.basis}
