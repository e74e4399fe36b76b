# E(X) = the SMAL parameters of a shape: the stored factors of file rows they reproduce, else
# a Levenberg-Marquardt fit through the fixed SMAL decoder (spec2shape.models.components.smal).
_target_: spec2shape.models.components.SMALEncoder
n_vertices: ${..n_vertices}
dim: ${..dim}
latent_dim: ${..latent_dim}
fit_steps: 30       # LM iterations from the rest pose (meshes without stored parameters)
tolerance: 1.0e-4   # RMS vertex distance (normalised units) for stored parameters to count
