"""The result tables one evaluation run writes and reads back (CSV + Markdown).

``shape_from_spectrum.csv`` holds one row per method (``model``, ``nn_spectrum``, …) and one
column per input resolution (``full``, ``res1000``, …), raw errors in the data's squared
length unit; ``shape_from_spectrum.json`` beside it the run's metadata (``k``, ``use_rho``,
``dataset``, the length unit). The evaluation callbacks write them, ``report`` merges them
across runs; both use only the readers and writers here, so the format has one home.
Markdown cells are printed at one power-of-ten scale (:func:`choose_scale`; the paper prints
shape-from-spectrum errors ×1e-5).
"""

from __future__ import annotations

import csv
import math
import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from spec2shape.errors import InputError

__all__ = [
    "RESULTS_CSV",
    "RESULTS_JSON",
    "read_results_csv",
    "write_table",
    "resolution_columns",
    "resolution_of",
    "column_label",
    "format_markdown_table",
    "find_results_csv",
    "choose_scale",
]

RESULTS_CSV = "shape_from_spectrum.csv"
RESULTS_JSON = "shape_from_spectrum.json"
# The paper prints shape-from-spectrum errors ×1e-5.
DEFAULT_SCALE = 1e5


def read_results_csv(path: str | os.PathLike) -> tuple[list[str], dict[str, dict[str, float]]]:
    """Read a results CSV (first column ``method``, then one column per resolution).

    Returns
    -------
    columns : list of str
    rows : dict
        method → {column → float}; empty cells become NaN.
    """
    path = Path(path)
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            raise InputError(f"{path}: empty results file; re-run the evaluation.") from None
        if not header or header[0] != "method":
            raise InputError(
                f"{path}: first header cell must be 'method', found {header[:1]}; this is not "
                "a ShapeFromSpectrumTable results file."
            )
        columns = header[1:]
        rows: dict[str, dict[str, float]] = {}
        for line_no, row in enumerate(reader, start=2):
            if len(row) != len(header):
                raise InputError(
                    f"{path}, line {line_no}: {len(row)} cells but the header has {len(header)}."
                )
            try:
                rows[row[0]] = {
                    c: float(v) if v != "" else math.nan
                    for c, v in zip(columns, row[1:], strict=True)
                }
            except ValueError as err:
                raise InputError(
                    f"{path}, line {line_no}: non-numeric error value ({err})."
                ) from None
    return columns, rows


def write_table(
    path: str | os.PathLike, columns: Sequence[str], rows: dict[str, dict[str, float]]
) -> None:
    """Write ``rows`` (name → {column → raw value}) as a CSV with a leading ``method`` column.

    Values are written with ``repr`` precision; missing entries are empty cells.
    """
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["method", *columns])
        for name, values in rows.items():
            cells = []
            for c in columns:
                v = values.get(c)
                cells.append("" if v is None or math.isnan(v) else repr(float(v)))
            writer.writerow([name, *cells])


def resolution_of(column: str) -> int | None:
    """Vertex count of a resolution column (``"res1000"`` → 1000); None for ``"full"``, 0 for a
    name without a number."""
    if column == "full":
        return None
    digits = re.findall(r"\d+", column)
    return int(digits[-1]) if digits else 0


def resolution_columns(variants) -> list[str]:
    """``"full"`` followed by the variant columns from the finest to the coarsest mesh, the
    paper's column order (full, 1000, 500, 200)."""
    return ["full", *sorted(variants, key=lambda c: -(resolution_of(c) or 0))]


def column_label(column: str) -> str:
    """Human-readable column header: ``full`` → "full res.", ``res500`` → "500 v"."""
    if column == "full":
        return "full res."
    n = resolution_of(column)
    return f"{n} v" if n else column


def format_markdown_table(
    columns: Sequence[str], rows: dict[str, dict[str, float]], *, scale: float = DEFAULT_SCALE
) -> str:
    """Markdown table of errors multiplied by ``scale`` (default 1e5, i.e. printed ×1e-5).

    A value may be a float or a ``(mean, std)`` pair (printed ``mean ± std``). Missing values
    render as "–".
    """
    head = "| method | " + " | ".join(column_label(c) for c in columns) + " |"
    sep = "|---|" + "---:|" * len(columns)
    lines = [head, sep]
    for name, values in rows.items():
        cells = []
        for c in columns:
            cells.append(_cell(values.get(c), scale))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _cell(value, scale: float) -> str:
    if isinstance(value, tuple):
        mean, std = value
        if mean is None or math.isnan(mean):
            return "–"
        return _number(mean * scale) + ("" if math.isnan(std) else f" ± {_number(std * scale)}")
    return "–" if value is None or math.isnan(value) else _number(value * scale)


def _number(x: float) -> str:
    """Two decimals; three significant digits below 0.01, so no non-zero value reads 0.00."""
    return f"{x:.2f}" if x == 0 or abs(x) >= 0.005 or not math.isfinite(x) else f"{x:.3g}"


def find_results_csv(run_dir: str | os.PathLike) -> Path:
    """The single ``shape_from_spectrum.csv`` at or below ``run_dir`` (or ``run_dir`` itself).

    Raises
    ------
    ValueError
        None found, or several (ambiguous).
    """
    run_dir = Path(run_dir)
    if run_dir.is_file() and run_dir.name == RESULTS_CSV:
        return run_dir
    csvs = sorted(run_dir.rglob(RESULTS_CSV))
    if not csvs:
        raise InputError(
            f"{run_dir}: no {RESULTS_CSV} found below this directory; run "
            "`python src/eval.py ckpt_path=...` (or training with the evaluation callbacks) "
            "for this run first."
        )
    if len(csvs) > 1:
        listed = ", ".join(str(c) for c in csvs)
        raise InputError(
            f"{run_dir}: several {RESULTS_CSV} files below it ({listed}); pass the directory "
            "of the one you mean."
        )
    return csvs[0]


def choose_scale(values: Iterable[float]) -> float:
    """A power of ten that prints the values as O(1) numbers: 1e5 for errors ~1e-5 (faces
    in metres, the paper's ×1e-5), 1 for errors ~1 (unit-size synthetic shapes).

    Uses the median of the positive finite values, so an exact 0 or a rounding-level
    entry does not set the scale.
    """
    finite = [abs(v) for v in values if v is not None and math.isfinite(v) and v != 0]
    if not finite:
        return 1.0
    return 10.0 ** (-math.floor(math.log10(float(np.median(finite)))))
