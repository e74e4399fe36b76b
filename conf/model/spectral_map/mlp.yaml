# π / ρ; in_features and out_features are set by the model config.
_target_: spec2shape.models.components.SpectralMLP
in_features: ???
out_features: ???
hidden: [80, 160, 320, 640, 320, 160, 80]
input_norm: true
bn_momentum: 0.1   # torch convention (running ← 0.9 running + 0.1 batch); authors: 0.01
bn_eps: 1.0e-5     # authors' Keras layers: 1e-3 (model=mesh_mlp_authors)
