"""The units of the applications' numbers, and the short summary ``src/apply.py`` prints.

Every driver returns its numbers under descriptive names (``shape_error``,
``spectral_error_rho``, ``seconds_optimisation``, …); :func:`number_units` gives each scalar
among them (nested ones by their dotted path, e.g. ``evaluation.mean_error.ours``) its unit
from those names, in one table (:data:`UNIT_RULES`):

* ``length²`` — mean squared vertex distances (``shape_error*``, the style-transfer
  ``signal/*`` and ``result_to_style_shape``), in the dataset's ``length_unit``²;
* ``length`` — distances (``max_displacement``, ``corner_max_deviation_*``), in
  ``length_unit``;
* unit-free — spectral errors ``Σ_i |λ̂_i − λ_i| / λ_i`` (``spectral_error*``,
  ``error_rho*``, ``error_fem*``, ``distance_style_to_*``, ``spectral_distance/*``, the
  point-spectrum ``errors``), relative eigenvalue errors (``rel_error``), geodesic matching
  errors divided by √area (``mean_error``), ratios, the edit refinement's ``rest_drift``
  (mean ``|Δλ|/λ`` off the edited bands) and ``misfit`` (mean squared relative misfit);
* ``%``, ``s`` — ``percent_under``, ``seconds*``.

:func:`with_units` adds ``length_unit`` and this ``units`` map to ``numbers.json``;
:func:`apply_summary` is what ``src/apply.py`` prints: the headline numbers with their units,
then the files written.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from pathlib import Path

__all__ = ["UNIT_RULES", "apply_summary", "length_unit_of", "number_units", "with_units"]

# (pattern on a path component, unit kind): the innermost component that matches a rule
# decides (statistics such as ``mean`` skipped); kind None marks counts and indices.
UNIT_RULES: tuple[tuple[str, str | None], ...] = (
    (r"^(n_|edited_closer|steps|restarts|wins|closer_to|verdicts|stop)|_row$|_vertices$", None),
    (r"^seconds", "s"),
    (r"^percent", "%"),
    (r"^(shape_error|signal/|result_to_style_shape)", "length²"),
    (r"^(max_displacement|corner_max_deviation)", "length"),
    (
        r"^(spectral_error|error_rho|error_fem|distance_style_to|spectral_distance|"
        r"fem_distance_to_mu|errors$)",
        "unit-free (Σ|Δλ|/λ)",
    ),
    (r"^(rel_error|start_rel_error|max_rel_error|rest_drift)", "unit-free (|Δλ|/λ)"),
    (r"^misfit", "unit-free (mean ((λ−μ)/μ)²)"),
    (r"^mean_error$", "unit-free (geodesic / √area)"),
    (r"^(signal_over_autoencoder_error|realised_gain|share_of_requested_change)", "unit-free"),
)
# Subtrees that hold settings, not results (never given units, never printed).
_SETTINGS = {"config", "settings", "options", "files", "thresholds", "curves", "bands"}
# Statistics of a number (shape_error/result: {mean, std, median}) take its unit.
_STATISTICS = {"mean", "std", "median", "edited", "unedited_baseline"}


def _kind(path: tuple[str, ...]) -> str | None:
    for part in reversed(path):
        if part in _STATISTICS:
            continue
        for pattern, kind in UNIT_RULES:
            if re.search(pattern, part):
                return kind
    return None


def _scalars(numbers: Mapping, prefix: tuple[str, ...] = ()):
    for key, value in numbers.items():
        path = (*prefix, str(key))
        if str(key) in _SETTINGS:
            continue
        if isinstance(value, Mapping):
            yield from _scalars(value, path)
        elif isinstance(value, int | float) and not isinstance(value, bool):
            yield path, value
        elif hasattr(value, "ndim") and getattr(value, "ndim", 1) == 0:  # numpy scalar
            yield path, value.item()


def number_units(numbers: Mapping, length_unit: str | None) -> dict[str, str]:
    """Dotted path → unit of every scalar result in ``numbers`` whose unit is known
    (:data:`UNIT_RULES`); lengths in ``length_unit`` ("length unit" when unknown)."""
    length = length_unit or "length unit"
    names = {"length²": f"{length}²", "length": length}
    units = {}
    for path, _ in _scalars(numbers):
        kind = _kind(path)
        if kind is not None:
            units[".".join(path)] = names.get(kind, kind)
    return units


def length_unit_of(data) -> str | None:
    """The dataset's declared ``length_unit`` (:class:`~spec2shape.runs.inputs.RunData`'s file
    attributes; ``units`` in older ICT files), None when it declares none."""
    attrs = getattr(data, "attrs", None) or {}
    unit = attrs.get("length_unit") or attrs.get("units")
    return None if unit is None else str(unit)


def with_units(numbers: dict, length_unit: str | None) -> dict:
    """``numbers`` with ``length_unit`` and the ``units`` map (:func:`number_units`) added,
    as ``numbers.json`` records them."""
    return {**numbers, "length_unit": length_unit, "units": number_units(numbers, length_unit)}


def apply_summary(name: str, paths: list[Path], max_numbers: int = 14) -> str:
    """The lines ``src/apply.py`` prints: the headline numbers of ``numbers.json`` (those
    with a unit, at most ``max_numbers``) and the files written."""
    lines = [f"{name}: wrote {len(paths)} files"]
    json_path = next((p for p in reversed(paths) if Path(p).name == "numbers.json"), None)
    if json_path is not None and Path(json_path).is_file():
        numbers = json.loads(Path(json_path).read_text())
        units = numbers.get("units") or {}
        shown = [
            (".".join(path), value, units[".".join(path)])
            for path, value in _scalars(numbers)
            if ".".join(path) in units
        ]
        if shown:
            unit_note = (
                f", lengths in {numbers['length_unit']}" if numbers.get("length_unit") else ""
            )
            lines.append(f"numbers ({json_path.name}{unit_note}):")
            width = max(len(path) for path, _, _ in shown[:max_numbers])
            for path, value, unit in shown[:max_numbers]:
                text = "n/a" if value is None or not math.isfinite(value) else f"{value:.4g}"
                lines.append(f"  {path:<{width}}  {text} {unit}".rstrip())
            if len(shown) > max_numbers:
                lines.append(f"  … {len(shown) - max_numbers} more in {json_path.name}")
    lines.append("files:")
    lines += [f"  {path}" for path in paths]
    return "\n".join(lines)
