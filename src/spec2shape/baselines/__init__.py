"""Optimisation baselines that recover a shape from its spectrum by gradient descent through
the differentiable spectrum layer (:mod:`spec2shape.spectral.autograd`): isospectralization
of a surface or of a planar domain (Cosmo et al. 2019) and test-time refinement of a trained
decoder's latent code.
"""

from spec2shape.baselines.isospectralization import (
    IsospectralizationConfig,
    IsospectralizationResult,
    isospectralize,
)
from spec2shape.baselines.latent_refinement import refine_latent
from spec2shape.baselines.planar_isospectralization import (
    PlanarIsospectralizationConfig,
    isospectralize_planar,
)

__all__ = [
    "IsospectralizationConfig",
    "IsospectralizationResult",
    "PlanarIsospectralizationConfig",
    "isospectralize",
    "isospectralize_planar",
    "refine_latent",
]
