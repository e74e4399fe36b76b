"""Prepare the COMA faces dataset (Ranjan et al. 2018) with cubic-FEM spectra.

Two sources:

raw   the COMA registrations. Register at https://coma.is.tue.mpg.de and download the
      registered meshes; expected layout
          <root>/<subject>/<expression>/<expression>.<frame>.ply
      e.g. <root>/FaceTalk_170725_00137_TA/bareteeth/bareteeth.000001.ply (12 subjects, FLAME
      topology, 5,023 vertices). Eyeballs are removed (3,931 vertices remain), every 10th
      frame of the training subjects is kept, one subject is held out for test, and the
      first 100 test shapes are decimated to 1000/500/200 vertices (variants).

mat   the authors' preprocessed release (Marin et al. 2020): data.zip from
      github.com/riccardomarin/InstantRecoveryFromSpectrum (data/download_data.py), with
          <mat_dir>/coma_FEM.mat           meshes_noeye [N,3931,3], noeye_evals_FEM3 [N,>=31]
          <mat_dir>/remeshed_{200,500,1000}.mat   all_evals_FEM3 (optional)
          <mat_dir>/PI_coma.mat            PI, 1-based point-cloud vertex indices (optional)
      plus --faces-from, a FLAME/COMA mesh giving the faces (e.g. any raw COMA .ply).
      The released eigenvalues (cubic FEM, K=30) are imported; --k 60 recomputes them.

Deterministic from --seed; re-running with an existing --out resumes the spectra.

Examples:
  python data_prep/coma.py raw /data/COMA --out data/coma.h5 --workers 2
  python data_prep/coma.py mat /data/instant/data --faces-from template.ply --out data/coma.h5
"""

from __future__ import annotations

import argparse
import sys

from spec2shape.cli import add_debug_flag
from spec2shape.sources.cli import HelpFormatter, add_prep_arguments, prep_options, run_prep
from spec2shape.sources.coma import import_coma_mat, prepare_coma


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    sub = parser.add_subparsers(dest="source", required=True)
    raw = sub.add_parser("raw", help="raw COMA registrations (.ply)", formatter_class=HelpFormatter)
    raw.add_argument("root", help="COMA folder <root>/<subject>/<expression>/*.ply")
    raw.add_argument("--every", type=int, default=10, help="frame stride")
    raw.add_argument(
        "--test-every",
        type=int,
        default=1,
        help="frame stride over the test subject (1: all frames)",
    )
    raw.add_argument(
        "--test-subject",
        action="append",
        default=None,
        help="held-out subject (repeatable; default: last in sorted order)",
    )
    raw.add_argument("--keep-eyes", action="store_true", help="do not remove the eyeballs")
    raw.add_argument(
        "--eyeball-index-file",
        default=None,
        help="0-based eyeball vertex indices (.npy or text) instead of detecting "
        "them as the non-largest connected components",
    )
    raw.add_argument(
        "--variants",
        default="1000,500,200",
        help="vertex counts of the decimated test variants ('' for none)",
    )
    raw.add_argument(
        "--n-variant-shapes",
        type=int,
        default=100,
        help="test shapes decimated per variant",
    )
    raw.add_argument(
        "--point-fraction",
        type=float,
        default=0.2,
        help="fraction of vertices in the fixed point cloud",
    )
    raw.add_argument("--k", type=int, default=60, help="eigenvalues λ1..λk stored")
    mat = sub.add_parser(
        "mat", help="the authors' coma_FEM.mat release", formatter_class=HelpFormatter
    )
    mat.add_argument("mat_dir", help="folder with coma_FEM.mat (+ remeshed_*.mat, PI_coma.mat)")
    mat.add_argument(
        "--faces-from",
        default=None,
        help="FLAME/COMA mesh with the faces (5,023 or 3,931 vertices)",
    )
    mat.add_argument(
        "--k",
        type=int,
        default=None,
        help="default: keep the released K; larger: recompute all spectra",
    )
    for p in (raw, mat):
        p.add_argument("--out", required=True, help="output dataset .h5")
        p.add_argument(
            "--val-fraction",
            type=float,
            default=0.05,
            help="validation size / training size, drawn from unused frames of "
            "the training subjects",
        )
        add_prep_arguments(p, k=False, spectra=False)
    raw.add_argument("--no-spectra", action="store_true", help="write shapes only")
    add_debug_flag(parser)
    args = parser.parse_args(argv)

    def prepare() -> None:
        common = dict(val_fraction=args.val_fraction, options=prep_options(args))
        if args.source == "raw":
            prepare_coma(
                args.root,
                args.out,
                every=args.every,
                test_every=args.test_every,
                test_subjects=args.test_subject,
                noeye=not args.keep_eyes,
                eyeball_index_file=args.eyeball_index_file,
                variant_targets=[int(t) for t in args.variants.split(",") if t.strip()],
                n_variant_shapes=args.n_variant_shapes,
                point_fraction=args.point_fraction,
                **common,
            )
        else:
            import_coma_mat(args.mat_dir, args.out, faces_from=args.faces_from, **common)

    return run_prep("coma", prepare, out=args.out)


if __name__ == "__main__":
    sys.exit(main())
