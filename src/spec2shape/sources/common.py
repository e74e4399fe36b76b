"""What the preparation functions share: their options, build-or-resume, seeded splits,
provenance checks.

Every ``prepare_*`` function takes its source's own parameters (shapes, ranges, fractions)
and one :class:`PrepOptions` for what they all share: how many eigenvalues, of which FEM
order, with how many processes, from which seed, and whether to rebuild, compute the
spectra, show progress. Each source states its defaults as a ``PrepOptions`` value (the
synthetic default stores K = 30 with 2 workers, the real-data sources K = 60).

Each ``prepare_*`` function writes its dataset file once and then fills the spectra; an
existing file is kept (unless ``overwrite``) so that a re-run after an interruption only
computes the spectra still missing (:func:`spec2shape.data.spectra.compute_spectra` skips
the rows flagged in ``evals_done``).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spec2shape.config import check_bool, check_int
from spec2shape.errors import ConfigError, InputError

log = logging.getLogger(__name__)

SPLIT_NAMES = ("train", "val", "test")
FEM_ORDERS = (1, 2, 3)


@dataclass(frozen=True)
class PrepOptions:
    """The options every ``prepare_*`` function shares (validated on construction).

    Attributes
    ----------
    K : int or None
        Eigenvalues λ1..λK stored per shape (≥ 1). None only where a source already holds
        eigenvalues it can keep (:func:`spec2shape.sources.coma.import_coma_mat`).
    order : int
        FEM degree of the spectra: 1, 2 or 3 (cubic, the project's default).
    workers : int
        Processes for the spectra (≥ 1); some sources also parse or decimate with them.
    seed : int
        Seed of the source's sampling and of its train/val/test split.
    overwrite : bool
        Rebuild an existing file from scratch (default: keep it and resume its spectra).
    spectra : bool
        Compute the spectra after writing the shapes (False: shapes only).
    progress : bool
        Show progress bars.
    """

    K: int | None = 60
    order: int = 3
    workers: int = 1
    seed: int = 0
    overwrite: bool = False
    spectra: bool = True
    progress: bool = True

    def __post_init__(self) -> None:
        # Command-line and Hydra values arrive as "30" or 30.0 too: store them as ints.
        if self.K is not None:
            fix = "the number of eigenvalues stored per shape, e.g. K=60"
            object.__setattr__(self, "K", check_int(self.K, "K", fix=fix))
        if self.order not in FEM_ORDERS:
            raise ConfigError(
                f"order={self.order!r}: the FEM degree must be one of {FEM_ORDERS} (3 = cubic)."
            )
        object.__setattr__(self, "workers", check_int(self.workers, "workers"))
        object.__setattr__(self, "seed", check_int(self.seed, "seed", minimum=0))
        for name in ("overwrite", "spectra", "progress"):
            check_bool(getattr(self, name), name)

    def require_K(self, source: str) -> int:
        """``K`` as an int, else a :class:`ConfigError` saying that ``source`` needs one."""
        if self.K is None:
            raise ConfigError(
                f"{source}: PrepOptions.K=None; pass the eigenvalues to store, e.g. "
                "PrepOptions(K=60)."
            )
        return int(self.K)


# The real-data sources' defaults: 60 cubic eigenvalues, one process, seed 0.
DEFAULT_OPTIONS = PrepOptions()


def build_or_resume(
    out: str | Path,
    build: Callable[[], None],
    options: PrepOptions,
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
    options : PrepOptions
        ``overwrite`` calls ``build`` even if ``out`` could be kept; ``spectra`` (False:
        shapes only), ``order``, ``workers`` and ``progress`` drive the spectra.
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
    if options.overwrite or not (out.exists() if reuse is None else reuse(out)):
        build()
    elif reuse is None:
        log.info("%s exists: resuming its spectra (pass overwrite to rebuild)", out)
    else:
        log.info("%s exists with the same parameters; resuming its spectra", out)
    if options.spectra:
        from spec2shape.data.spectra import compute_spectra

        compute_spectra(
            out, order=options.order, workers=options.workers, progress=options.progress
        )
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
