"""Prepare a dataset from any folder of meshes in vertex correspondence (cubic-FEM spectra).

For registrations sharing one connectivity: FAUST (http://faust.is.tue.mpg.de, registration
required: MPI-FAUST/training/registrations/tr_reg_000.ply ... tr_reg_099.ply, 6,890
vertices), DFAUST (https://dfaust.is.tue.mpg.de, registrations exported to .ply/.obj), or
your own data. Expected layout:
    <root>/<pattern>   one mesh per file (.ply/.obj/.off/.stl, optionally .gz), all with the
                       same vertex count and identical faces
Files are sorted by relative path; a file whose connectivity differs from the first one is
an error naming it. Labels are parsed from relative paths with regexes (first group):
    --label subject='tr_reg_(\\d)\\d'        (FAUST: 10 poses per subject)
Splits: random by --split fractions, or by label value with --split-by/--test-values.
Deterministic from --seed; an existing --out resumes its spectra.

Examples:
  python data_prep/mesh_folder.py MPI-FAUST/training/registrations --out data/faust.h5 \\
      --label subject='tr_reg_(\\d)\\d' --split-by subject --test-values 8 9
  python data_prep/mesh_folder.py my_meshes --pattern '**/*.obj' --out data/mine.h5
"""

from __future__ import annotations

import argparse
import sys

from spec2shape.cli import add_debug_flag
from spec2shape.data.schema import LENGTH_UNITS
from spec2shape.sources.cli import (
    HelpFormatter,
    add_prep_arguments,
    prep_options,
    run_prep,
    split_fractions,
)
from spec2shape.sources.mesh_folder import prepare_mesh_folder


def _label(text: str) -> tuple[str, str]:
    name, sep, regex = text.partition("=")
    if not sep or not name or not regex:
        raise argparse.ArgumentTypeError(f"expected NAME=REGEX, got {text!r}")
    return name, regex


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument("root", help="folder of meshes")
    parser.add_argument("--out", required=True, help="output dataset .h5")
    parser.add_argument(
        "--pattern",
        default="*.ply",
        help="glob relative to root ('**/*.obj' recurses)",
    )
    parser.add_argument(
        "--label",
        type=_label,
        action="append",
        default=[],
        metavar="NAME=REGEX",
        help="per-file label from the relative path",
    )
    parser.add_argument("--split", default="0.8,0.1,0.1", help="train,val,test fractions")
    parser.add_argument(
        "--split-by",
        default=None,
        metavar="NAME",
        help="split by this label's values instead of at random",
    )
    parser.add_argument(
        "--test-values",
        nargs="+",
        default=[],
        help="with --split-by: label values forming the test split",
    )
    parser.add_argument(
        "--val-values",
        nargs="+",
        default=[],
        help="with --split-by: label values forming the validation split "
        "(default: a --split share of the other shapes)",
    )
    parser.add_argument(
        "--length-unit",
        required=True,
        choices=sorted(LENGTH_UNITS),
        help="unit of the meshes' coordinates (the training objective is computed in metres)",
    )
    add_prep_arguments(parser)
    add_debug_flag(parser)
    args = parser.parse_args(argv)
    if args.split_by is None and (args.test_values or args.val_values):
        parser.error("--test-values/--val-values need --split-by")
    return run_prep(
        "mesh_folder",
        lambda: prepare_mesh_folder(
            args.root,
            args.out,
            pattern=args.pattern,
            labels=dict(args.label),
            fractions=split_fractions(args.split),
            split_label=args.split_by,
            test_values=args.test_values,
            val_values=args.val_values,
            length_unit=args.length_unit,
            options=prep_options(args),
        ),
        out=args.out,
    )


if __name__ == "__main__":
    sys.exit(main())
