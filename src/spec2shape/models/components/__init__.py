"""Network building blocks (encoders, decoders, spectral maps)."""

from .linear import LinearDecoder, LinearEncoder
from .mlp import MeshDecoder, MeshEncoder, SpectralMLP
from .pointnet import PointNetEncoder
from .smal import SMALDecoder, SMALEncoder

__all__ = [
    "LinearDecoder",
    "LinearEncoder",
    "MeshDecoder",
    "MeshEncoder",
    "PointNetEncoder",
    "SMALDecoder",
    "SMALEncoder",
    "SpectralMLP",
]
