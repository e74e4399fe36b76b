"""HDF5 dataset files: one file per prepared dataset (schema in ``docs/dataset_format.md``).

A file holds N shapes either with *shared connectivity* (``vertices`` [N, n, d] float32 and one
``faces`` [m, 3] int32 array) or *ragged* (per-shape arrays concatenated along axis 0 with
``vertex_offsets`` / ``face_offsets`` [N + 1] int64; faces index the shape's own vertices).
``evals`` [N, K] float64 holds λ1..λK (constant mode dropped) and ``evals_done`` [N] bool says
which rows are computed; ``compute_spectra`` fills them in place, chunk by chunk.

:func:`write_dataset` creates a file atomically (temporary file + :func:`os.replace`);
:func:`open_dataset` returns a validated, read-only :class:`DatasetFile`.

The format lives in :mod:`.schema`, writing in :mod:`.writer` and the validated reader in
:mod:`.reader`; this module is the public entry point that re-exports them.
"""

from spec2shape.data.reader import DatasetFile, ShapeGroup, Variant, open_dataset, read_failures
from spec2shape.data.schema import (
    FORMAT_NAME,
    FORMAT_VERSION,
    SPLIT_NAMES,
    default_prepare_hint,
    spec2shape_version,
)
from spec2shape.data.writer import write_dataset

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "SPLIT_NAMES",
    "DatasetFile",
    "ShapeGroup",
    "Variant",
    "default_prepare_hint",
    "open_dataset",
    "read_failures",
    "spec2shape_version",
    "write_dataset",
]
