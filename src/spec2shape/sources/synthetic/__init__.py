"""Procedural synthetic datasets, the embedded default: :mod:`.tubes` (3D tubes: straight
ones whose spectrum determines them, ``synthetic``, and articulated ones with style and pose
factors, ``synthetic_articulated``) and :mod:`.contours` (2D star-shaped planar domains,
``synthetic2d``). Their public names are re-exported here, so the Hydra targets
``spec2shape.sources.synthetic.prepare_synthetic`` / ``prepare_synthetic2d`` stay short.
"""

from spec2shape.sources.common import matches_existing, random_split
from spec2shape.sources.synthetic.contours import (
    Synthetic2DConfig,
    generate_synthetic2d,
    polygon_area,
    prepare_synthetic2d,
    sample_contour_factors,
    star_contour,
)
from spec2shape.sources.synthetic.tubes import (
    SyntheticConfig,
    TubePose,
    TubeStyle,
    generate_synthetic,
    prepare_synthetic,
    sample_tube_factors,
    tube_faces,
    tube_vertices,
)

__all__ = [
    "TubeStyle",
    "TubePose",
    "SyntheticConfig",
    "Synthetic2DConfig",
    "tube_faces",
    "tube_vertices",
    "sample_tube_factors",
    "generate_synthetic",
    "prepare_synthetic",
    "star_contour",
    "sample_contour_factors",
    "generate_synthetic2d",
    "prepare_synthetic2d",
    "random_split",
    "polygon_area",
    "matches_existing",
]
