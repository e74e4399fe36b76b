"""What the preparation functions share: build-or-resume, seeded splits, provenance checks.

Each ``prepare_*`` function writes its dataset file once and then fills the spectra; an
existing file is kept (unless ``overwrite``) so that a re-run after an interruption only
computes the spectra still missing (:func:`spec2shape.data.spectra.compute_spectra` skips
the rows flagged in ``evals_done``).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from spec2shape.errors import InputError

log = logging.getLogger(__name__)

SPLIT_NAMES = ("train", "val", "test")


def build_or_resume(
    out: str | Path,
    build: Callable[[], None],
    overwrite: bool,
    order: int,
    workers: int,
    progress: bool,
    spectra: bool = True,
    *,
    reuse: Callable[[Path], bool] | None = None,
) -> Path:
    """Write ``out`` with ``build`` unless it can be kept, then compute its missing spectra.

    Parameters
    ----------
    out : path-like
        The dataset ``.h5`` file that ``build`` writes.
    build : callable () -> None
        Writes the whole file (shapes, splits, labels; no spectra).
    overwrite : bool
        Call ``build`` even if ``out`` could be kept.
    order, workers : int
        FEM order and worker processes of the spectra.
    progress : bool
        Show a progress bar for the spectra.
    spectra : bool
        Compute the spectra after writing (False: shapes only).
    reuse : callable (Path) -> bool, optional
        Decides whether an existing ``out`` is kept, e.g. only when it was made with the same
        parameters (it may raise ``ValueError`` for a file made differently). Default: any
        existing file is kept.

    Returns
    -------
    Path
        ``out``.
    """
    out = Path(out)
    if overwrite or not (out.exists() if reuse is None else reuse(out)):
        build()
    elif reuse is None:
        log.info("%s exists: resuming its spectra (pass overwrite to rebuild)", out)
    else:
        log.info("%s exists with the same parameters; resuming its spectra", out)
    if spectra:
        from spec2shape.data.spectra import compute_spectra

        compute_spectra(out, order=order, workers=workers, progress=progress)
    return out


def random_split(
    n: int, fractions=(0.8, 0.1, 0.1), seed: int = 0, groups: np.ndarray | None = None
) -> np.ndarray:
    """Seeded train/val/test assignment.

    Parameters
    ----------
    n : int
        Number of shapes.
    fractions : (float, float, float)
        Train, validation and test fractions (normalised to sum to 1).
    seed : int
    groups : ndarray, int, shape (n,), optional
        Group label per shape; when given, whole groups are assigned to one split (so test
        groups are unseen in training).

    Returns
    -------
    split : ndarray, str (``"train" | "val" | "test"``), shape (n,)
    """
    frac = np.asarray(fractions, dtype=np.float64)
    if frac.shape != (3,) or (frac < 0).any() or frac.sum() <= 0:
        raise InputError(
            f"split fractions must be three non-negative numbers (train, val, test) with a "
            f"positive sum, got {fractions!r}."
        )
    frac = frac / frac.sum()
    rng = np.random.default_rng(seed)
    keys = np.arange(n) if groups is None else np.unique(groups)
    order = rng.permutation(keys.size)
    bounds = np.round(np.cumsum(frac)[:2] * keys.size).astype(int)
    which = np.empty(keys.size, dtype=np.int64)
    which[order[: bounds[0]]] = 0
    which[order[bounds[0] : bounds[1]]] = 1
    which[order[bounds[1] :]] = 2
    if groups is None:
        idx = which
    else:
        idx = which[np.searchsorted(keys, groups)]
    return np.asarray(SPLIT_NAMES)[idx]


def parameters_json(params: dict) -> dict:
    """Round-trip through JSON so tuples compare equal to the lists read back from a file."""
    return json.loads(json.dumps(params, sort_keys=True, default=str))


def matches_existing(path: Path, generator: str, params: dict) -> bool:
    """True if ``path`` holds a dataset made by ``generator`` with exactly ``params``.

    Raises
    ------
    ValueError
        If the file exists but was made differently (the message says how to proceed).
    """
    from spec2shape.data.store import open_dataset

    if not path.exists():
        return False
    with open_dataset(path) as ds:
        attrs = ds.attrs
    stored, wanted = attrs.get("parameters", {}), parameters_json(params)
    # Files written before the rename of spec2shape.datasets name the old module path.
    made_by = str(attrs.get("generator", "")).replace(
        "spec2shape.datasets.", "spec2shape.sources.", 1
    )
    if made_by != generator or stored != wanted:
        diff = sorted(k for k in set(stored) | set(wanted) if stored.get(k) != wanted.get(k))
        raise InputError(
            f"{path}: existing dataset was made by generator {attrs.get('generator')!r} with "
            f"different parameters (differing: {diff}); pass overwrite=True to regenerate it or "
            "choose another path."
        )
    return True
