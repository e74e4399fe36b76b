"""Fill (or refresh) the Laplace–Beltrami spectra of a spec2shape dataset file.

Computes λ1..λk with Lagrange FEM of the given order (cubic by default) for every main shape
and every resolution variant, in place and resumably: re-running after an interruption
continues with the shapes not yet done. Exits with status 1 if any shape failed (reasons are
logged and stored in the file's ``evals_failure`` field) unless --allow-failures is given.

Examples:
    python data_prep/compute_spectra.py data/synthetic.h5 --k 60 --workers 2
    python data_prep/compute_spectra.py data/coma.h5 --engine dask --scheduler tcp://head:8786
(--engine dask without --scheduler: a local Dask cluster of --workers processes; cluster
recipes, SLURM included, in docs/datasets.md.)
"""

from __future__ import annotations

import argparse
import logging
import sys

from spec2shape.data.spectra import compute_spectra
from spec2shape.sources.cli import HelpFormatter, run_prep


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("path", help="dataset .h5 file written by a data_prep script")
    parser.add_argument(
        "--order",
        type=int,
        default=3,
        choices=(1, 2, 3),
        help="FEM element degree (3 = cubic)",
    )
    parser.add_argument(
        "--k", type=int, default=None, help="eigenvalues per shape (default: the file's K)"
    )
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    parser.add_argument(
        "--engine",
        choices=("process", "dask"),
        default="process",
        help="who computes the shapes: the local process pool (default) or a Dask cluster",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        help="--engine dask: scheduler address (tcp://host:8786) or scheduler file "
        "(default: a local cluster of --workers processes)",
    )
    parser.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        help="shapes written per chunk (default: 8 x workers, of the cluster with dask)",
    )
    parser.add_argument(
        "--normalize",
        choices=("none", "area"),
        default="none",
        help="'area' multiplies eigenvalues by the surface area (ShapeDNA)",
    )
    parser.add_argument(
        "--boundary",
        choices=("neumann", "dirichlet"),
        default="neumann",
        help="boundary condition on open boundaries (stored in the file; 'dirichlet' needs "
        "every shape to have a boundary)",
    )
    parser.add_argument(
        "--allow-failures",
        action="store_true",
        help="exit 0 even if some shapes failed (their rows stay NaN)",
    )
    parser.add_argument(
        "--overwrite-evals",
        action="store_true",
        help="discard stored spectra (needed to change k/order/normalize/boundary)",
    )
    parser.add_argument(
        "--recompute-invalid",
        action="store_true",
        help="also recompute rows flagged done whose values are NaN/inf, negative or "
        "unsorted (the rows the dataset reader refuses)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)

    def prepare() -> None:
        report = compute_spectra(
            args.path,
            order=args.order,
            k=args.k,
            workers=args.workers,
            chunk_size=args.chunk_size,
            allow_failures=args.allow_failures,
            progress=not args.no_progress,
            normalize=args.normalize,
            boundary=args.boundary,
            overwrite_evals=args.overwrite_evals,
            recompute_invalid=args.recompute_invalid,
            engine=args.engine,
            scheduler=args.scheduler,
        )
        logging.getLogger("compute_spectra").info(
            "done: %d computed, %d already done, %d failed, %.1f s",
            report.computed,
            report.skipped,
            report.n_failed,
            report.seconds,
        )

    return run_prep("compute_spectra", prepare)


if __name__ == "__main__":
    sys.exit(main())
