"""The batch contract of the datamodules, in one place.

A batch (or a single dataset item) is a dict holding the shapes under exactly one of two
keys, which also says what kind of shapes they are:

* ``"vertices"`` — meshes in vertex correspondence, (B, n, d) (mode ``"mesh"``; the faces
  are the datamodule's shared ``faces``);
* ``"points"`` — point clouds, (B, p, d) (mode ``"points"``; no faces);

beside ``"evals"`` (B, k) and ``"index"`` (B,). Every consumer of batches (the model's
losses, the evaluation callbacks, the mesh logger, the explorer) reads the shapes through
:func:`batch_shapes`, so the rule and its error message exist once.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

from spec2shape.errors import InputError

__all__ = ["SHAPE_KEYS", "batch_shapes"]

# Batch key → datamodule mode.
SHAPE_KEYS: dict[str, Literal["mesh", "points"]] = {"vertices": "mesh", "points": "points"}


def batch_shapes(batch: Mapping[str, Any]) -> tuple[Any, Literal["mesh", "points"]]:
    """The shapes of a batch and their kind.

    Parameters
    ----------
    batch : mapping
        A datamodule batch or dataset item: exactly one of ``"vertices"`` / ``"points"``.

    Returns
    -------
    shapes : tensor or array, shape (B, n, d) or (n, d) for a single item
        ``batch["vertices"]`` or ``batch["points"]``, unchanged.
    kind : {"mesh", "points"}
        ``"mesh"`` for ``"vertices"`` (shapes on the datamodule's faces), ``"points"`` for
        point clouds.

    Raises
    ------
    InputError
        Neither or both keys present; the message lists the keys found.
    """
    found = [key for key in SHAPE_KEYS if key in batch]
    if len(found) != 1:
        raise InputError(
            "a batch must hold exactly one of 'vertices' (mesh mode) or 'points' (point-cloud "
            f"mode), the datamodule batch contract; got keys {sorted(batch)}."
        )
    return batch[found[0]], SHAPE_KEYS[found[0]]
