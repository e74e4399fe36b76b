"""The ``spectrum`` tool: mesh files → their Laplace–Beltrami eigenvalues (``.npy``/``.txt``).

``python src/spectrum.py shape.obj [more.ply.gz ...] --k 30 --order 3 --normalize none``
writes ``<name>.evals.npy`` and ``<name>.evals.txt`` (λ1..λk, the constant mode excluded,
one value per line with 17 significant digits) next to each input or into ``--out-dir``;
these files are valid eigenvalue inputs of ``src/apply.py``. The spectrum is
:func:`spec2shape.spectral.mesh_spectrum` (cubic FEM by default, as the training data);
``--component largest`` keeps the largest connected component of a mesh with several.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from spec2shape.geometry.io import load_mesh
from spec2shape.spectral import mesh_spectrum

from ..runs.inputs import write_eigenvalues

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
) -> list[Path]:
    """Spectrum of one mesh file written as ``<stem>.evals.<fmt>``; returns the written paths."""
    path = Path(path)
    vertices, faces = load_mesh(path)
    evals = mesh_spectrum(
        vertices, faces, k=k, order=order, normalize=normalize, component=component
    )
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
    args = parser.parse_args(argv)
    if args.out_dir is not None:
        parser.error(f"--out-dir is spelled --out now: pass --out {args.out_dir}")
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
        )
    return written
