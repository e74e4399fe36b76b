# D(z) = m + zW, a fixed linear shape model fitted from the data when training starts
# (spec2shape.models.components.linear): basis pca | stored (the dataset's own model).
_target_: spec2shape.models.components.LinearDecoder
n_vertices: ${..n_vertices}
dim: ${..dim}
latent_dim: ${..latent_dim}
basis: pca
