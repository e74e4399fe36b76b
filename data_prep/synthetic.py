"""Generate the procedural synthetic datasets (no download needed) with their spectra.

3D ("synthetic", the default training set): straight tubes in vertex correspondence whose
factors are all intrinsic (length, radius, elliptic section, radius profile, one bump), so the
spectrum determines the shape; closed (capped, watertight) or open (two boundary loops).
Cubic-FEM spectra λ1..λK. --articulated: the earlier family ("synthetic_articulated", for
style transfer): every style in 5 poses bent at two joints (near-isometric: the spectrum
barely sees the pose), 2,000 shapes, K = 60.

2D ("synthetic2d", --dim 2): star-shaped planar domains with smooth random Fourier
boundaries, boundary vertices in correspondence; Neumann spectra of the enclosed domain.

Deterministic from --seed and resumable: re-running the same command reuses the file and
computes only the spectra still missing. See docs/datasets.md.

Size guard: a request whose shapes exceed MAX_VERTICES vertices each or whose file would
exceed MAX_FILE_MB (estimated from shapes × vertices) is refused before anything is
written, unless --force (the default set is 1,500 × 386 vertices, a 9.1 MB file).

Examples:
  python data_prep/synthetic.py --out data/synthetic.h5 --workers 2
  python data_prep/synthetic.py --out data/synthetic_articulated.h5 --articulated
  python data_prep/synthetic.py --out data/synthetic_open.h5 --variant open
  python data_prep/synthetic.py --dim 2 --out data/synthetic2d.h5
"""

from __future__ import annotations

import argparse
import inspect
import sys
from functools import partial

from spec2shape.cli import add_debug_flag
from spec2shape.config import check_int
from spec2shape.errors import ConfigError
from spec2shape.sources.cli import HelpFormatter, prep_options, run_prep
from spec2shape.sources.synthetic import (
    Synthetic2DConfig,
    prepare_synthetic,
    prepare_synthetic2d,
)
from spec2shape.sources.synthetic.contours import SYNTHETIC2D_OPTIONS
from spec2shape.sources.synthetic.tubes import ARTICULATED, SYNTHETIC_OPTIONS

# The two 3D families' defaults: prepare_synthetic's own (conf/data/synthetic.yaml) and the
# articulated one (conf/data/synthetic_articulated.yaml).
DEFAULT_3D = {
    **{
        k: p.default
        for k, p in inspect.signature(prepare_synthetic).parameters.items()
        if p.default is not inspect.Parameter.empty and k != "options"
    },
    "K": SYNTHETIC_OPTIONS.K,
}
ARTICULATED_3D = {**DEFAULT_3D, **ARTICULATED, "n_shapes": 2000, "K": 60}

MAX_VERTICES = 100_000  # per shape: cubic-FEM spectra of larger shapes take minutes each
MAX_FILE_MB = 1024


def estimated_megabytes(n_shapes: int, n_vertices: int, dim: int = 3) -> float:
    """Size of the file's shapes: float32 vertices + the 20 % point subset, int64 faces."""
    shapes = n_shapes * n_vertices * dim * 4 * 1.2
    faces = 2 * n_vertices * 3 * 8
    return (shapes + faces) / 1e6


def fill_family_defaults(args) -> None:
    """Unset 3D options take the chosen family's defaults (default or ``--articulated``)."""
    family = ARTICULATED_3D if args.articulated else DEFAULT_3D
    for name in ("n_shapes", "k", "poses_per_style", "n_rings", "n_around"):
        if getattr(args, name) is None:
            setattr(args, name, family["K" if name == "k" else name])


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
    d2 = Synthetic2DConfig()  # the 2D defaults
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--out", required=True, help="output .h5 file")
    parser.add_argument("--dim", type=int, choices=(2, 3), default=3, help="3D tubes or 2D")
    parser.add_argument(
        "--n-shapes",
        type=int,
        default=None,
        help=f"number of shapes (3D: {DEFAULT_3D['n_shapes']}, articulated "
        f"{ARTICULATED_3D['n_shapes']}; 2D: {d2.n_shapes})",
    )
    parser.add_argument(
        "--K",
        dest="k",
        type=int,
        default=None,
        help=f"eigenvalues λ1..λK stored per shape (3D: {DEFAULT_3D['K']}, articulated "
        f"{ARTICULATED_3D['K']}; 2D: {SYNTHETIC2D_OPTIONS.K})",
    )
    parser.add_argument("--order", type=int, choices=(1, 2, 3), default=3, help="FEM degree")
    parser.add_argument("--seed", type=int, default=0, help="seed of shapes and split")
    parser.add_argument("--workers", type=int, default=2, help="processes for the spectra")
    parser.add_argument(
        "--variant", choices=("closed", "open"), default="closed", help="3D: capped or open"
    )
    parser.add_argument(
        "--articulated",
        action="store_true",
        help="3D: the articulated family (bent tubes in 5 poses per style; style transfer)",
    )
    parser.add_argument(
        "--poses-per-style",
        type=int,
        default=None,
        help=f"3D: poses per style ({DEFAULT_3D['poses_per_style']}, articulated "
        f"{ARTICULATED_3D['poses_per_style']})",
    )
    parser.add_argument(
        "--n-rings",
        type=int,
        default=None,
        help=f"3D: rings along the tube ({DEFAULT_3D['n_rings']}, articulated "
        f"{ARTICULATED_3D['n_rings']})",
    )
    parser.add_argument(
        "--n-around",
        type=int,
        default=None,
        help=f"3D: vertices per ring ({DEFAULT_3D['n_around']}, articulated "
        f"{ARTICULATED_3D['n_around']})",
    )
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
    if args.dim == 3:
        fill_family_defaults(args)
    else:
        args.n_shapes = d2.n_shapes if args.n_shapes is None else args.n_shapes
        args.k = SYNTHETIC2D_OPTIONS.K if args.k is None else args.k
    common = dict(n_shapes=args.n_shapes, options=prep_options(args))
    if args.dim == 3:
        ranges = (
            {
                k: ARTICULATED[k]
                for k in ARTICULATED
                if k not in ("poses_per_style", "n_rings", "n_around")
            }
            if args.articulated
            else {}
        )
        prepare = partial(
            prepare_synthetic,
            args.out,
            **ranges,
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
