"""Network building blocks (encoders, decoders, spectral maps)."""

from spec2shape.models.components.linear import LinearDecoder, LinearEncoder
from spec2shape.models.components.mlp import MeshDecoder, MeshEncoder, SpectralMLP
from spec2shape.models.components.pointnet import PointNetEncoder
from spec2shape.models.components.ridge_map import RidgeResidualMap
from spec2shape.models.components.smal import SMALDecoder, SMALEncoder

__all__ = [
    "LinearDecoder",
    "LinearEncoder",
    "MeshDecoder",
    "MeshEncoder",
    "PointNetEncoder",
    "RidgeResidualMap",
    "SMALDecoder",
    "SMALEncoder",
    "SpectralMLP",
]
