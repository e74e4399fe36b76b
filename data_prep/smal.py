"""Generate the SMAL animals dataset (Zuffi et al. 2017) with cubic-FEM spectra.

Raw data: register at https://smal.is.tue.mpg.de and download the SMAL model (research-only
licence); the files needed are
    <dir>/smal_CVPR2017.pkl        the model (chumpy pickle; chumpy is NOT required)
    <dir>/smal_CVPR2017_data.pkl   family shape Gaussians (cluster_means, cluster_cov)

4,430 animals (886 per family: felidae, canidae, equidae, bovidae, hippopotamidae), shape
betas drawn from their family's Gaussian, random poses (root fixed, other joints within
--max-angle radians about random axes), posed by linear blend skinning (3,889 vertices,
shared faces). --test-cov-scale > 1 draws the test animals from a wider Gaussian (the
paper's matching test). Deterministic from --seed; an existing --out resumes its spectra.

Example:
  python data_prep/smal.py --model smal/smal_CVPR2017.pkl \\
      --data smal/smal_CVPR2017_data.pkl --out data/smal.h5 --workers 2
"""

from __future__ import annotations

import argparse
import sys

from spec2shape.cli import add_debug_flag
from spec2shape.sources.cli import (
    HelpFormatter,
    add_prep_arguments,
    prep_options,
    run_prep,
    split_fractions,
)
from spec2shape.sources.smal import SMAL_N_SHAPES, prepare_smal


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("--model", required=True, help="path of smal_CVPR2017.pkl")
    parser.add_argument("--data", required=True, help="path of smal_CVPR2017_data.pkl")
    parser.add_argument("--out", required=True, help="output dataset .h5")
    parser.add_argument(
        "--n-shapes",
        type=int,
        default=SMAL_N_SHAPES,
        help="animals in total, equal per family",
    )
    parser.add_argument(
        "--split",
        default="0.8,0.1,0.1",
        help="train,val,test fractions within each family",
    )
    parser.add_argument(
        "--test-cov-scale",
        type=float,
        default=1.0,
        help="covariance factor for the test animals",
    )
    parser.add_argument(
        "--max-angle",
        type=float,
        default=0.3,
        help="largest joint rotation, radians",
    )
    parser.add_argument(
        "--point-fraction",
        type=float,
        default=0.2,
        help="fraction of vertices in the fixed point cloud",
    )
    add_prep_arguments(parser)
    add_debug_flag(parser)
    args = parser.parse_args(argv)
    return run_prep(
        "smal",
        lambda: prepare_smal(
            args.model,
            args.data,
            args.out,
            n_shapes=args.n_shapes,
            fractions=split_fractions(args.split),
            test_cov_scale=args.test_cov_scale,
            max_angle=args.max_angle,
            point_fraction=args.point_fraction,
            options=prep_options(args),
        ),
        out=args.out,
    )


if __name__ == "__main__":
    sys.exit(main())
