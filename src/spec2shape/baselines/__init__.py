"""Optimisation baselines that recover a shape from its spectrum without a learned model."""

from .isospectralization import (
    IsospectralizationConfig,
    IsospectralizationResult,
    isospectralize,
)
from .planar_isospectralization import PlanarIsospectralizationConfig, isospectralize_planar

__all__ = [
    "IsospectralizationConfig",
    "IsospectralizationResult",
    "PlanarIsospectralizationConfig",
    "isospectralize",
    "isospectralize_planar",
]
