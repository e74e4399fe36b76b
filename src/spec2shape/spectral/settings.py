"""How a dataset's spectra were computed, as one value stored with the data.

A shape from spectrum model maps the eigenvalues its training spectra were computed with:
the same discretisation (Lagrange order of the FEM), the same normalisation (none, or the
surface scaled to unit area) and the same boundary condition. A spectrum computed later for a
user's mesh (``src/apply.py``, the explorer, the applications' FEM re-checks) must use
exactly those settings, or the model sees a systematically shifted input (P1 overestimates
λ_i by O(h²), 1 % on a 2,500-vertex sphere at λ30; area normalisation rescales every λ).

:class:`SpectrumSettings` is that value. ``compute_spectra`` writes it into the dataset file
(the ``evals`` group's attributes ``order``, ``normalize``, ``boundary``, see
``docs/dataset_format.md``) and every consumer reads it back with
:meth:`SpectrumSettings.from_attrs` — no call site restates an order or a normalisation; the
defaults below are the project's one statement of them (cubic FEM, unnormalised, Neumann).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from spec2shape.errors import InputError

__all__ = ["NORMALIZATIONS", "ORDERS", "SpectrumSettings"]

ORDERS = (1, 2, 3)
NORMALIZATIONS = ("none", "area")
BOUNDARIES = ("neumann", "dirichlet")


@dataclass(frozen=True)
class SpectrumSettings:
    """The FEM settings of a spectrum λ1..λk.

    Attributes
    ----------
    order : {1, 2, 3}
        Lagrange element order (3 = cubic, the project's default).
    normalize : {"none", "area"}
        ``"area"`` scales the surface to unit area first (λ × area).
    boundary : {"neumann", "dirichlet"}
        Boundary condition on open meshes (closed meshes: Neumann, the only spectrum).
    """

    order: int = 3
    normalize: str = "none"
    boundary: str = "neumann"

    def __post_init__(self):
        if isinstance(self.order, bool) or self.order not in ORDERS:
            raise InputError(f"FEM order must be one of {ORDERS}, got {self.order!r}.")
        if self.normalize not in NORMALIZATIONS:
            raise InputError(
                f"spectrum normalisation must be one of {NORMALIZATIONS}, got {self.normalize!r}."
            )
        if self.boundary not in BOUNDARIES:
            raise InputError(
                f"boundary condition must be one of {BOUNDARIES}, got {self.boundary!r}."
            )

    @classmethod
    def from_attrs(cls, attrs: Mapping[str, Any], source: str = "dataset") -> SpectrumSettings:
        """The settings recorded in a dataset's ``evals`` attributes.

        A key the file does not hold (files written before it was recorded) takes the
        default, and so does the writer's "not recorded" order (0: no spectra computed yet,
        -1: spectra supplied without their order); a value that is not a valid setting is an
        :class:`InputError` naming ``source`` and the attribute.
        """
        values: dict[str, Any] = {}
        order = attrs.get("order")
        if order is not None and int(order) > 0:
            values["order"] = int(order)
        normalize = attrs.get("normalize")
        if normalize not in (None, "", False):
            values["normalize"] = _text(normalize)
        boundary = attrs.get("boundary")
        if boundary not in (None, ""):
            values["boundary"] = _text(boundary)
        try:
            return cls(**values)
        except InputError as err:
            raise InputError(
                f"{source}: the evals attributes record an invalid spectrum setting ({err}); "
                "recompute the spectra with `python data_prep/compute_spectra.py <file> "
                "--overwrite-evals`."
            ) from err

    def to_attrs(self) -> dict[str, Any]:
        """The attributes :meth:`from_attrs` reads (``order``, ``normalize``, ``boundary``)."""
        return asdict(self)

    def spectrum(
        self,
        vertices,
        faces,
        k: int,
        *,
        component: str = "error",
        source: str = "mesh",
    ) -> np.ndarray:
        """λ1..λk of a mesh computed with these settings (:func:`spectral.mesh_spectrum`).

        ``component`` is the caller's policy for a mesh of several connected pieces
        (``"error"`` or ``"largest"``), not a property of the dataset.
        """
        from spec2shape.spectral.api import mesh_spectrum

        return mesh_spectrum(
            vertices,
            faces,
            k=k,
            order=self.order,
            normalize=self.normalize,
            boundary=self.boundary,
            component=component,
            source=source,
        )

    def describe(self) -> str:
        """``"P3, unnormalised, Neumann"``: for logs and figure captions."""
        norm = "unnormalised" if self.normalize == "none" else "unit area"
        return f"P{self.order}, {norm}, {self.boundary.capitalize()}"


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)
