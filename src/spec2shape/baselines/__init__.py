"""Optimisation baselines that recover a shape from its spectrum without a learned model."""

from .isospectralization import (
    IsospectralizationConfig,
    IsospectralizationResult,
    isospectralize,
)

__all__ = ["IsospectralizationConfig", "IsospectralizationResult", "isospectralize"]
