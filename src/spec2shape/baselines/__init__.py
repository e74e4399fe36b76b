"""Baselines that learn no network: isospectralization of a surface or of a planar domain
(Cosmo et al. 2019) and test-time refinement of a trained decoder's latent code, both by
gradient descent through the differentiable spectrum layer (:mod:`spec2shape.spectral.autograd`);
and the closed-form ridge solver of the linear λ → shape baseline
(:mod:`spec2shape.baselines.ridge`).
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
