"""Generate the procedural synthetic datasets (no download needed) with their spectra.

3D ("synthetic", the default training set): articulated tubes in vertex correspondence with
two known factors, style (length, radius, cross-section, radius profile: changes the
spectrum) and pose (bending at two joints: near-isometric, barely changes it); closed
(capped, watertight) or open (two boundary loops). Cubic-FEM spectra λ1..λK.

2D ("synthetic2d", --dim 2): star-shaped planar domains with smooth random Fourier
boundaries, boundary vertices in correspondence; Neumann spectra of the enclosed domain.

Deterministic from --seed and resumable: re-running the same command reuses the file and
computes only the spectra still missing. See docs/datasets.md.

Size guard: a request whose shapes exceed MAX_VERTICES vertices each or whose file would
exceed MAX_FILE_MB (estimated from shapes × vertices) is refused before anything is
written, unless --force (the default set is 2,000 × 386 vertices, 12.5 MB).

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
from spec2shape.config import check_int
from spec2shape.errors import ConfigError
from spec2shape.sources.cli import HelpFormatter, prep_kwargs, run_prep
from spec2shape.sources.synthetic import (
    Synthetic2DConfig,
    SyntheticConfig,
    prepare_synthetic,
    prepare_synthetic2d,
)

MAX_VERTICES = 100_000  # per shape: cubic-FEM spectra of larger shapes take minutes each
MAX_FILE_MB = 1024


def estimated_megabytes(n_shapes: int, n_vertices: int, dim: int = 3) -> float:
    """Size of the file's shapes: float32 vertices + the 20 % point subset, int64 faces."""
    shapes = n_shapes * n_vertices * dim * 4 * 1.2
    faces = 2 * n_vertices * 3 * 8
    return (shapes + faces) / 1e6


def check_size(args) -> None:
    """Refuse a request above the documented limits unless ``--force`` (module docstring)."""
    n_shapes = check_int(args.n_shapes, "--n-shapes")
    if args.dim == 3:
        n_vertices = check_int(args.n_rings, "--n-rings", minimum=3) * check_int(
            args.n_around, "--n-around", minimum=3
        )
        what = f"--n-rings {args.n_rings} x --n-around {args.n_around}"
    else:
        n_vertices = check_int(args.n_boundary, "--n-boundary", minimum=3)
        what = f"--n-boundary {args.n_boundary}"
    check_int(args.k, "--K")
    size = estimated_megabytes(n_shapes, n_vertices, args.dim)
    if args.force or (n_vertices <= MAX_VERTICES and size <= MAX_FILE_MB):
        return
    raise ConfigError(
        f"{what} = {n_vertices:,} vertices per shape × {n_shapes:,} shapes: about {size:,.0f} "
        f"MB (limits: {MAX_VERTICES:,} vertices per shape, {MAX_FILE_MB:,} MB per file); "
        "lower the resolution or the number of shapes, or pass --force."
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
    parser.add_argument(
        "--force",
        action="store_true",
        help=f"allow more than {MAX_VERTICES:,} vertices per shape or {MAX_FILE_MB:,} MB",
    )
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

    def checked_prepare():  # inside run_prep: a refusal is one message, exit status 2
        check_size(args)
        return prepare()

    return run_prep("synthetic", checked_prepare, timed=True, out=args.out)


if __name__ == "__main__":
    sys.exit(main())
