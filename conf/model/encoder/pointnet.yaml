_target_: spec2shape.models.components.PointNetEncoder
dim: ${..dim}
latent_dim: ${..latent_dim}
point_features: [64, 128]
hidden: [64]
point_activation: none  # paper / authors' code: batch norm only; "relu" = classic PointNet
bn_momentum: 0.1   # per-point batch norms, torch convention; authors: 0.01
bn_eps: 1.0e-5     # authors' Keras layers: 1e-3 (model=pointnet_authors)
