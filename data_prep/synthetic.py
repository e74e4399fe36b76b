"""Generate the procedural synthetic datasets (no download needed) with their spectra.

3D ("synthetic", the default training set): articulated tubes in vertex correspondence with
two known factors, style (length, radius, cross-section, radius profile: changes the
spectrum) and pose (bending at two joints: near-isometric, barely changes it); closed
(capped, watertight) or open (two boundary loops). Cubic-FEM spectra λ1..λK.

2D ("synthetic2d", --dim 2): star-shaped planar domains with smooth random Fourier
boundaries, boundary vertices in correspondence; Neumann spectra of the enclosed domain.

Deterministic from --seed and resumable: re-running the same command reuses the file and
computes only the spectra still missing. See docs/datasets.md.

Examples:
  python data_prep/synthetic.py --out data/synthetic.h5 --workers 2
  python data_prep/synthetic.py --out data/synthetic_open.h5 --variant open
  python data_prep/synthetic.py --dim 2 --out data/synthetic2d.h5
"""

from __future__ import annotations

import argparse
import sys
from functools import partial

from spec2shape.cli import add_debug_flag
from spec2shape.sources.cli import HelpFormatter, prep_kwargs, run_prep
from spec2shape.sources.synthetic import (
    Synthetic2DConfig,
    SyntheticConfig,
    prepare_synthetic,
    prepare_synthetic2d,
)


def main(argv: list[str] | None = None) -> int:
    d3, d2 = SyntheticConfig(), Synthetic2DConfig()  # the defaults
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--out", required=True, help="output .h5 file")
    parser.add_argument("--dim", type=int, choices=(2, 3), default=3, help="3D tubes or 2D")
    parser.add_argument("--n-shapes", type=int, default=d3.n_shapes, help="number of shapes")
    parser.add_argument(
        "--K", dest="k", type=int, default=60, help="eigenvalues λ1..λK stored per shape"
    )
    parser.add_argument("--order", type=int, choices=(1, 2, 3), default=3, help="FEM degree")
    parser.add_argument("--seed", type=int, default=0, help="seed of shapes and split")
    parser.add_argument("--workers", type=int, default=2, help="processes for the spectra")
    parser.add_argument(
        "--variant", choices=("closed", "open"), default="closed", help="3D: capped or open"
    )
    parser.add_argument(
        "--poses-per-style", type=int, default=d3.poses_per_style, help="3D: poses per style"
    )
    parser.add_argument("--n-rings", type=int, default=d3.n_rings, help="3D: rings along the tube")
    parser.add_argument("--n-around", type=int, default=d3.n_around, help="3D: vertices per ring")
    parser.add_argument(
        "--split-by",
        choices=("shape", "style"),
        default="shape",
        help="3D: split shapes at random, or whole styles (test styles unseen)",
    )
    parser.add_argument(
        "--n-boundary", type=int, default=d2.n_boundary, help="2D: contour vertices"
    )
    parser.add_argument("--n-harmonics", type=int, default=d2.n_harmonics, help="2D: Fourier terms")
    parser.add_argument(
        "--target-triangles",
        type=int,
        default=d2.target_triangles,
        help="2D: interior triangles per domain for the spectrum (max_area = area / this)",
    )
    parser.add_argument("--overwrite", action="store_true", help="regenerate an existing file")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_debug_flag(parser)
    args = parser.parse_args(argv)
    common = dict(n_shapes=args.n_shapes, **prep_kwargs(args))
    if args.dim == 3:
        prepare = partial(
            prepare_synthetic,
            args.out,
            poses_per_style=args.poses_per_style,
            n_rings=args.n_rings,
            n_around=args.n_around,
            variant=args.variant,
            split_by=args.split_by,
            **common,
        )
    else:
        prepare = partial(
            prepare_synthetic2d,
            args.out,
            n_boundary=args.n_boundary,
            n_harmonics=args.n_harmonics,
            target_triangles=args.target_triangles,
            **common,
        )
    return run_prep("synthetic", prepare, timed=True)


if __name__ == "__main__":
    sys.exit(main())
