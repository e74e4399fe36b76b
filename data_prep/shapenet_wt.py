"""Prepare the ShapeNet-watertight dataset (PointNet inputs) with cubic-FEM spectra.

Raw data: ShapeNetCore v1 (https://shapenet.org, registration required; research/educational
licence) made watertight with the method of Huang, Su & Guibas 2018, "Robust watertight
manifold surface generation method for ShapeNet models" (code: github.com/hjwdzh/Manifold or
ManifoldPlus). Expected layout, one folder per class synset:
    <root>/<synset>/<model>.obj      or   <root>/<synset>/<model>/model.obj   (.obj.gz too)
Default classes: airplane 02691156, watercraft 04530566, display 03211117, chair 03001627.

Meshes with several components or artifacts (degenerate faces, non-manifold, boundary
edges) are pruned and logged with their reason (also in <out>.pruned.tsv); the others are
decimated to <= 10,000 vertices and get 500 surface points. After the spectra, training
shapes with outlying spectra move to the split "excluded" (test shapes are kept);
--prune-only re-runs just that step with another --outlier-threshold.

Deterministic from --seed; re-running resumes the mesh processing (cache <out>.parts/) and
the spectra.

Example:
  python data_prep/shapenet_wt.py /data/shapenet_watertight --out data/shapenet_wt.h5 \\
      --classes airplane watercraft display chair --workers 2
"""

from __future__ import annotations

import argparse
import sys

from spec2shape.cli import add_debug_flag
from spec2shape.sources.cli import HelpFormatter, add_prep_arguments, prep_options, run_prep
from spec2shape.sources.shapenet_wt import (
    DEFAULT_CLASSES,
    DEFAULT_OUTLIER_THRESHOLD,
    prepare_shapenet_wt,
    prune_spectral_outliers,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("root", nargs="?", help="folder of <synset>/ class folders")
    parser.add_argument("--out", required=True, help="output dataset .h5")
    parser.add_argument(
        "--classes",
        nargs="+",
        default=list(DEFAULT_CLASSES),
        help="class names, aliases (boat, screen) or synset ids",
    )
    parser.add_argument(
        "--max-vertices",
        type=int,
        default=10000,
        help="decimate larger meshes to at most this many vertices",
    )
    parser.add_argument("--n-points", type=int, default=500, help="surface points per shape")
    parser.add_argument(
        "--max-per-class",
        type=int,
        default=None,
        help="random subset of at most this many meshes per class",
    )
    parser.add_argument(
        "--split",
        default="0.8,0.1,0.1",
        help="train,val,test fractions per class",
    )
    parser.add_argument(
        "--outlier-threshold",
        type=float,
        default=DEFAULT_OUTLIER_THRESHOLD,
        help="max |modified z| of log-eigenvalues kept in training (<= 0 disables)",
    )
    parser.add_argument(
        "--prune-only",
        action="store_true",
        help="only re-run the outlier pruning of an existing --out",
    )
    add_prep_arguments(parser, workers_help="processes for mesh processing and spectra")
    add_debug_flag(parser)
    args = parser.parse_args(argv)
    threshold = args.outlier_threshold if args.outlier_threshold > 0 else None

    def prepare() -> None:
        if args.prune_only:
            if threshold is None:
                parser.error("--prune-only needs a positive --outlier-threshold")
            prune_spectral_outliers(args.out, threshold=threshold)
            return
        if args.root is None:
            parser.error("root is required (unless --prune-only)")
        prepare_shapenet_wt(
            args.root,
            args.out,
            classes=args.classes,
            max_vertices=args.max_vertices,
            n_points=args.n_points,
            max_per_class=args.max_per_class,
            fractions=[float(x) for x in args.split.split(",")],
            outlier_threshold=threshold,
            options=prep_options(args),
        )

    return run_prep("shapenet_wt", prepare, out=args.out)


if __name__ == "__main__":
    sys.exit(main())
