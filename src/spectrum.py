"""Eigenvalues of mesh files: ``python src/spectrum.py mesh.obj --k 30 [--order 3]``.

Writes ``<name>.evals.npy`` / ``.txt`` (see spec2shape.apps.spectrum_tool) and prints the paths.
"""

import logging

from spec2shape.apps.spectrum_tool import main
from spec2shape.cli import run_main


def _print_written(argv: list[str]) -> int:
    for path in main(argv):
        print(path)
    return 0


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    run_main("spectrum", _print_written)
