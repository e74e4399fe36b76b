"""Interactive spectrum-driven shape exploration in the browser (the paper's supplementary
video): edit the eigenvalues of a shape and watch D(π(μ)) change at every slider move.

:mod:`.session` holds the state and the maths of one update (GUI-free, tested and
benchmarked directly); :mod:`.app` puts it on a viser page; :mod:`.run` is
``src/explore.py``. Needs the ``explorer`` extra (``pip install -e ".[explorer]"``).
"""

from spec2shape.explorer.session import Decoded, Edit, ExplorerSession, Shape

__all__ = ["Decoded", "Edit", "ExplorerSession", "Shape"]
