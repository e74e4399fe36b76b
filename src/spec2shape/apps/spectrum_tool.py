"""The ``spectrum`` tool: mesh files → their Laplace–Beltrami eigenvalues (``.npy``/``.txt``).

``python src/spectrum.py shape.obj [more.ply.gz ...] --k 30 --order 3 --normalize none``
writes ``<name>.evals.npy`` and ``<name>.evals.txt`` (λ1..λk, the constant mode excluded,
one value per line with 17 significant digits) next to each input or into ``--out-dir``;
these files are valid eigenvalue inputs of ``src/apply.py``. The spectrum is
:func:`spec2shape.spectral.mesh_spectrum` (cubic FEM by default, as the training data);
``--component largest`` keeps the largest connected component of a mesh with several;
``--weld`` first merges vertices at identical positions (a mesh whose seams were written with
duplicated vertices falls apart into pieces along them; the refusal says how many coincide).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from spec2shape.cli import add_debug_flag
from spec2shape.config import check_int, check_output_dir
from spec2shape.errors import InputError
from spec2shape.geometry.checks import DisconnectedMeshError
from spec2shape.geometry.io import clean_mesh, load_mesh
from spec2shape.runs.inputs import write_eigenvalues
from spec2shape.spectral import mesh_spectrum

log = logging.getLogger(__name__)

__all__ = ["compute_file_spectrum", "main"]


def _stem(path: Path) -> str:
    name = path.name[:-3] if path.name.lower().endswith(".gz") else path.name
    return name.rsplit(".", 1)[0]


def compute_file_spectrum(
    path,
    k: int = 30,
    order: int = 3,
    normalize: str = "none",
    component: str = "error",
    out_dir=None,
    formats=("npy", "txt"),
    weld: bool = False,
) -> list[Path]:
    """Spectrum of one mesh file written as ``<stem>.evals.<fmt>``; returns the written paths.

    ``weld`` merges vertices at identical positions first (``clean_mesh``, ``tol=0``).
    Errors name the file and the command-line flag that fixes them.
    """
    path = Path(path)
    vertices, faces = load_mesh(path)
    if weld:
        vertices, faces, _ = clean_mesh(vertices, faces, source=str(path))
    try:
        evals = mesh_spectrum(
            vertices, faces, k=k, order=order, normalize=normalize, component=component,
            source=str(path),
        )  # fmt: skip
    except DisconnectedMeshError as err:
        fix = "pass --weld (merge them) and/or " if err.n_coincident else "pass "
        seam = (
            f"; {err.n_coincident} vertices lie exactly on another vertex (a seam with "
            "duplicated vertices, not a real gap, may have split the surface)"
            if err.n_coincident
            else ""
        )
        raise InputError(
            f"{path}: the mesh has {err.n_components} connected components, so its spectrum "
            f"starts with {err.n_components} zero eigenvalues{seam}; {fix}--component largest "
            "to keep the largest piece."
        ) from err
    target = Path(out_dir) if out_dir else path.parent
    target.mkdir(parents=True, exist_ok=True)
    return [write_eigenvalues(target / f"{_stem(path)}.evals.{fmt}", evals) for fmt in formats]


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("meshes", nargs="+", help="mesh files (obj/ply/off/stl, optionally .gz)")
    parser.add_argument("--k", type=int, default=30, help="number of eigenvalues λ1..λk")
    parser.add_argument("--order", type=int, default=3, choices=(1, 2, 3), help="FEM order")
    parser.add_argument(
        "--normalize",
        default="none",
        choices=("none", "area"),
        help="'area': scale-invariant λ·A (ShapeDNA)",
    )
    parser.add_argument(
        "--component",
        default="error",
        choices=("error", "largest"),
        help="several connected components: refuse, or keep the largest",
    )
    parser.add_argument(
        "--out", default=None, metavar="DIR", help="output directory; default: next to each mesh"
    )
    parser.add_argument("--out-dir", default=None, help=argparse.SUPPRESS)  # renamed to --out
    parser.add_argument("--format", nargs="+", default=["npy", "txt"], choices=("npy", "txt"))
    parser.add_argument(
        "--weld", action="store_true", help="merge vertices at identical positions first"
    )
    add_debug_flag(parser)
    args = parser.parse_args(argv)
    if args.out_dir is not None:
        parser.error(f"--out-dir is spelled --out now: pass --out {args.out_dir}")
    check_int(args.k, "--k", fix="pass the number of eigenvalues λ1..λk, e.g. --k 30.")
    if args.out is not None:
        check_output_dir(args.out, "--out")
    written = []
    for mesh in args.meshes:
        written += compute_file_spectrum(
            mesh,
            args.k,
            args.order,
            args.normalize,
            args.component,
            args.out,
            tuple(args.format),
            weld=args.weld,
        )
    return written
