"""Prepare the ICT-FaceKit face dataset (a COMA stand-in) with cubic-FEM spectra.

Raw data: the FaceXModel/ folder of the ICT Face Model Light,
https://github.com/USC-ICT/ICT-FaceKit (MIT license):

  git clone https://github.com/USC-ICT/ICT-FaceKit
  python data_prep/ict_facekit.py --raw-dir ICT-FaceKit/FaceXModel --out data/ict_face.h5

Expected layout of --raw-dir (each .obj may also be gzipped as .obj.gz):
  generic_neutral_mesh.obj         26,719-vertex neutral face/head
  identity000.obj .. identity099.obj   identity PCA modes (same topology)
  browDown_L.obj, jawOpen.obj, ...     expression blendshapes (ARKit names)
  vertex_indices.json              lists the expression names

Shapes = neutral + Σ identity weights ~ N(0, 1) × (identity − neutral) + sparse expression
weights in [0, 1] × (expression − neutral), restricted to the narrow or full face region,
carried onto a decimated template by barycentric coordinates. Identities are split
80/10/10 (test identities unseen in training); test shapes also get 1000/500/200-vertex
re-meshed copies and non-uniformly resampled point clouds. Deterministic from --seed and
resumable (re-running continues the spectra). See docs/datasets.md.

Out-of-distribution test sets (extra splits after the in-distribution rows; used by the
DistributionShiftTable evaluation, docs/results/parametric/):
  --ood-identities N            N identities drawn with a larger spread,
                                N(0, --ood-identity-scale²) (default 2.0; training: 1.0),
                                showing the training expressions     -> split ood_identity
  --ood-expression-identities N N identities drawn as in training, showing
                                --ood-expression-types new expression combinations (no
                                training prototype uses the same blendshapes; up to
                                --ood-max-active blendshapes each)   -> split ood_expression
COMA's protocol (the ict_coma benchmark, docs/results/ict_coma/): --protocol sequences:
12 identities (11 training, 1 test subject) + 1 validation identity, each performing the
same 12 expressions as 14-frame onset-to-extreme sequences (11 x 12 x 14 = 1,848 training
shapes), the val / test identity sub-sampled to 100 frames:
  python data_prep/ict_facekit.py --raw-dir ICT-FaceKit/FaceXModel --out data/ict_coma.h5 \
      --protocol sequences --region full --template-vertices 2000
Leave-one-subject-out folds in one file (--folds F: fold i tests on identity 12 - i and
validates on the next fold subject; every fold subject keeps all its frames, its 100-frame
sub-sample and the re-meshed variants; train with data=ict_coma_folds data.fold=i):
  python data_prep/ict_facekit.py --raw-dir ICT-FaceKit/FaceXModel --out data/ict_coma_folds.h5 \
      --protocol sequences --region full --template-vertices 2000 --folds 6
The file also stores the face model on the template (linear_model/: neutral, identity and
expression modes) whose coefficients are factors/identity_weights and
factors/expression_weights: the latent of model=ict_basis.
"""

from __future__ import annotations

import argparse
import sys

from spec2shape.cli import add_debug_flag
from spec2shape.sources.cli import HelpFormatter, prep_options, run_prep
from spec2shape.sources.ict_facekit import REGIONS, ICTFaceConfig, prepare_ict_face


def _template(value: str) -> int | None:
    return None if value.lower() in ("none", "full", "0") else int(value)


def main(argv: list[str] | None = None) -> int:
    d = ICTFaceConfig()  # the defaults
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument(
        "--raw-dir", required=True, help="the ICT-FaceKit FaceXModel/ folder (see above)"
    )
    parser.add_argument("--out", required=True, help="output .h5 file")
    parser.add_argument(
        "--region", choices=sorted(REGIONS), default=d.region, help="part of the head kept"
    )
    parser.add_argument(
        "--template-vertices",
        type=_template,
        default=d.template_vertices,
        help="decimated template size, or 'none' for the full-resolution region",
    )
    parser.add_argument(
        "--n-identities", type=int, default=d.n_identities, help="random identities drawn"
    )
    parser.add_argument(
        "--expressions-per-identity",
        type=int,
        default=d.expressions_per_identity,
        help="expressions per identity (the neutral face is one of them)",
    )
    parser.add_argument(
        "--n-expression-types",
        type=int,
        default=d.n_expression_types,
        help="expression types (label expression) the random expressions are drawn from",
    )
    parser.add_argument(
        "--max-active", type=int, default=d.max_active, help="blendshapes per expression"
    )
    parser.add_argument(
        "--identity-scale",
        type=float,
        default=d.identity_scale,
        help="standard deviation of the identity-mode weights",
    )
    parser.add_argument(
        "--n-identity-modes",
        type=int,
        default=d.n_identity_modes,
        help="identity (shape) modes of the model used",
    )
    parser.add_argument(
        "--expressions", nargs="*", default=None, help="blendshape names (default: all)"
    )
    parser.add_argument(
        "--resolutions",
        type=int,
        nargs="*",
        default=d.resolutions,
        help="vertex counts of the re-meshed test variants",
    )
    parser.add_argument(
        "--point-fraction",
        type=float,
        default=d.point_fraction,
        help="fraction of vertices in the fixed point cloud",
    )
    parser.add_argument(
        "--nonuniform-strength",
        type=float,
        default=d.nonuniform_strength,
        help="density contrast of the non-uniformly sampled test point clouds",
    )
    parser.add_argument(
        "--fractions",
        type=float,
        nargs=3,
        default=d.fractions,
        metavar=("TRAIN", "VAL", "TEST"),
        help="identity split fractions (test identities are unseen in training)",
    )
    parser.add_argument(
        "--ood-identities",
        type=int,
        default=d.ood_identities,
        help="identities of the ood_identity split, drawn with --ood-identity-scale (0: none)",
    )
    parser.add_argument(
        "--ood-identity-scale",
        type=float,
        default=d.ood_identity_scale,
        help="identity-weight spread of the ood_identity split, relative to training",
    )
    parser.add_argument(
        "--ood-expression-identities",
        type=int,
        default=d.ood_expression_identities,
        help="identities of the ood_expression split (unseen blendshape combinations; 0: none)",
    )
    parser.add_argument(
        "--ood-expression-types",
        type=int,
        default=d.ood_expression_types,
        help="expression types per identity of the ood_expression split",
    )
    parser.add_argument(
        "--ood-max-active",
        type=int,
        default=None,
        help="blendshapes per ood_expression expression (None: --max-active)",
    )
    parser.add_argument(
        "--protocol",
        choices=("random", "sequences"),
        default=d.protocol,
        help="random: identities x random expressions split by --fractions; sequences: "
        "COMA's protocol (every identity performs all --n-expression-types expressions as "
        "onset-to-extreme sequences; split by --identities-per-split)",
    )
    parser.add_argument(
        "--frames-per-sequence",
        type=int,
        default=d.frames_per_sequence,
        help="sequences: frames per expression sequence",
    )
    parser.add_argument(
        "--identities-per-split",
        type=int,
        nargs=3,
        default=list(d.identities_per_split),
        metavar=("TRAIN", "VAL", "TEST"),
        help="sequences: identities per split (COMA: 11 training subjects, 1 test subject)",
    )
    parser.add_argument(
        "--eval-shapes",
        type=int,
        default=d.eval_shapes,
        help="sequences: frames kept per validation / test identity (evenly spaced)",
    )
    parser.add_argument(
        "--subject-variation",
        type=float,
        default=d.subject_variation,
        help="sequences: per-identity blendshape weights of an expression are scaled by "
        "U(1 - v, 1)",
    )
    parser.add_argument(
        "--folds",
        type=int,
        default=d.folds,
        help="sequences: leave-one-subject-out folds stored in the file (0: none; F >= 2: "
        "fold i tests on the identity n-1-i, validates on the next fold subject)",
    )
    parser.add_argument(
        "--K", dest="k", type=int, default=60, help="eigenvalues λ1..λK stored per shape"
    )
    parser.add_argument(
        "--order", type=int, choices=(1, 2, 3), default=3, help="FEM degree (3 = cubic)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of identities, expressions, split"
    )
    parser.add_argument("--workers", type=int, default=2, help="processes for the spectra")
    parser.add_argument(
        "--overwrite", action="store_true", help="rebuild an existing --out from scratch"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_debug_flag(parser)
    args = parser.parse_args(argv)
    return run_prep(
        "ict_facekit",
        lambda: prepare_ict_face(
            args.raw_dir,
            args.out,
            region=args.region,
            template_vertices=args.template_vertices,
            n_identities=args.n_identities,
            expressions_per_identity=args.expressions_per_identity,
            n_expression_types=args.n_expression_types,
            max_active=args.max_active,
            identity_scale=args.identity_scale,
            n_identity_modes=args.n_identity_modes,
            expressions=args.expressions,
            resolutions=args.resolutions,
            point_fraction=args.point_fraction,
            nonuniform_strength=args.nonuniform_strength,
            fractions=args.fractions,
            ood_identities=args.ood_identities,
            ood_identity_scale=args.ood_identity_scale,
            ood_expression_identities=args.ood_expression_identities,
            ood_expression_types=args.ood_expression_types,
            ood_max_active=args.ood_max_active,
            protocol=args.protocol,
            frames_per_sequence=args.frames_per_sequence,
            identities_per_split=args.identities_per_split,
            eval_shapes=args.eval_shapes,
            subject_variation=args.subject_variation,
            folds=args.folds,
            options=prep_options(args),
        ),
        timed=True,
        out=args.out,
    )


if __name__ == "__main__":
    sys.exit(main())
