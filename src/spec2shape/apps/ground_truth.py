"""Exact ground truths of style transfer from a dataset's stored generating factors.

Some datasets are made by a generator whose factors the file stores, split into an
intrinsic *style* part (what the spectrum sees) and an extrinsic *pose* part (articulation,
expression). For such a file the ground truth of "the style of row s in the pose of row p"
is the generator evaluated at (style factors of s, pose factors of p), in the training
connectivity:

* **synthetic tubes** (``generator`` attribute ``…synthetic.prepare_synthetic``): style =
  ``factors/style_*`` (length, radius, ellipticity, radius profile, bump), pose =
  ``factors/pose_*`` (bend angles and azimuths), the generator
  :func:`~spec2shape.sources.synthetic.tubes.tube_vertices`;
* **linear models** (``linear_model/`` group, e.g. ICT-FaceKit): ``x = m + Σ_c w_c M_c`` with
  the coefficient blocks named by the group's ``factor_names``; identity blocks
  (:data:`STYLE_BLOCKS`, ``identity_weights``) come from s, all others
  (``expression_weights``) from p;
* **SMAL** (``smal_model/`` group): ``LBS(β_s, r_p)`` with ``factors/betas`` of s and
  ``factors/pose`` of p.

:func:`factor_model` picks the family from what the file holds and refuses a file without
factors with an :class:`~spec2shape.errors.InputError` naming the file, the missing group or
field and the fix. Every family is checked once against the file
(:meth:`FactorModel.check`): the factors of a row must regenerate that row's stored shape,
so a file written by another generator version is refused instead of giving wrong truths.

Every family also says how large a pose change is, :meth:`FactorModel.pose_magnitude`
(‖expression weights‖, Σ|bend|, ‖pose rotations‖), which the evaluation uses to draw triples
whose pose part is large (the extreme expressions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spec2shape.data.linear_model import GROUP as LINEAR_GROUP
from spec2shape.data.linear_model import read_linear_model
from spec2shape.data.smal_model import GROUP as SMAL_GROUP
from spec2shape.data.smal_model import has_smal_model, read_smal_model
from spec2shape.errors import InputError
from spec2shape.geometry.smal import lbs
from spec2shape.runs.inputs import RunData
from spec2shape.sources.synthetic.tubes import TubePose, TubeStyle, tube_vertices

__all__ = ["FactorModel", "STYLE_BLOCKS", "TUBES_GENERATOR", "factor_model"]

TUBES_GENERATOR = "spec2shape.sources.synthetic.prepare_synthetic"
# Coefficient blocks of a stored linear model that are intrinsic (the style donor's).
STYLE_BLOCKS = ("identity_weights",)
# Regenerated vs stored shape: float32 storage plus margin, relative to the shape's extent.
_CHECK_RTOL = 1e-4
# The tubes' bump factors, in TubeStyle's order (absent from files written before them).
_BUMP = ("amplitude", "position", "width")


@dataclass
class FactorModel:
    """A dataset's generator as a function of (style row, pose row).

    Attributes
    ----------
    family : {"synthetic_tubes", "linear_model", "smal"}
    data : RunData
    """

    family: str
    data: RunData
    _impl: object = None

    def shape(self, style_row: int, pose_row: int) -> np.ndarray:
        """The generator at (style factors of ``style_row``, pose factors of ``pose_row``).

        Returns
        -------
        ndarray, float64, shape (n, 3), in the training connectivity and the file's units.
        """
        return self._impl.shape(int(style_row), int(pose_row))

    def pose_magnitude(self, rows) -> np.ndarray:
        """(len(rows),) float64, how far each row's pose factors are from the rest pose."""
        return np.asarray([self._impl.pose_magnitude(int(r)) for r in np.atleast_1d(rows)])

    def check(self, row: int) -> None:
        """Raise :class:`InputError` unless row ``row``'s own factors regenerate it."""
        stored = self.data.vertices[row]
        gap = float(np.abs(self.shape(row, row) - stored).max())
        extent = float(np.ptp(stored, axis=0).max())
        if gap > _CHECK_RTOL * extent:
            raise InputError(
                f"{self.data.path}: the stored {self.family} factors of row {row} regenerate a "
                f"shape {gap:.3g} away from the stored one (extent {extent:.3g}); the file was "
                "written by another version of its generator: rebuild it with its data_prep "
                "script."
            )


class _Tubes:
    def __init__(self, data: RunData):
        self.data = data
        params = data.attrs.get("parameters", {})
        self.grid = (
            int(params["n_rings"]),
            int(params["n_around"]),
            params.get("variant", "closed") == "closed",
        )
        f = data.factors
        self.n_profile = len([n for n in f if n.startswith("style_profile_")])
        self.n_joints = len([n for n in f if n.startswith("pose_bend_")])

    def style(self, row: int) -> TubeStyle:
        f = self.data.factors
        return TubeStyle(
            float(f["style_length"][row]),
            float(f["style_radius"][row]),
            float(f["style_ellipticity"][row]),
            tuple(float(f[f"style_profile_{m + 1}"][row]) for m in range(self.n_profile)),
            *(float(f[f"style_bump_{n}"][row]) for n in _BUMP if f"style_bump_{n}" in f),
        )

    def pose(self, row: int) -> TubePose:
        f = self.data.factors
        return TubePose(
            tuple(float(f[f"pose_bend_{j + 1}"][row]) for j in range(self.n_joints)),
            tuple(float(f[f"pose_azimuth_{j + 1}"][row]) for j in range(self.n_joints)),
        )

    def shape(self, s: int, p: int) -> np.ndarray:
        return tube_vertices(self.style(s), self.pose(p), *self.grid)

    def pose_magnitude(self, row: int) -> float:
        return float(np.abs(self.pose(row).bend).sum())


class _Linear:
    def __init__(self, data: RunData):
        self.lm = read_linear_model(data.path)
        widths = [
            int(np.prod(np.shape(data.factors[name])[1:])) if name in data.factors else 0
            for name in self.lm.factor_names
        ]
        self.style_mask = np.concatenate(
            [
                np.full(w, name in STYLE_BLOCKS)
                for name, w in zip(self.lm.factor_names, widths, strict=True)
            ]
        )
        if not self.style_mask.any() or self.style_mask.all():
            raise InputError(
                f"{data.path}: '{LINEAR_GROUP}' coefficients {self.lm.factor_names} have no "
                f"identity block ({list(STYLE_BLOCKS)}) or nothing else; a style-transfer ground "
                "truth needs both an identity and an expression/pose block."
            )

    def shape(self, s: int, p: int) -> np.ndarray:
        c = self.lm.coefficients
        w = np.where(self.style_mask, c[s], c[p])
        return self.lm.shapes(w)[0]

    def pose_magnitude(self, row: int) -> float:
        return float(np.linalg.norm(self.lm.coefficients[row, ~self.style_mask]))


class _SMAL:
    def __init__(self, data: RunData):
        self.stored = read_smal_model(data.path)

    def shape(self, s: int, p: int) -> np.ndarray:
        return lbs(self.stored.model, self.stored.betas[s], self.stored.pose[p])

    def pose_magnitude(self, row: int) -> float:
        # The root rotation only orients the animal; articulation is the other joints.
        return float(np.linalg.norm(self.stored.pose[row, 1:]))


def factor_model(data: RunData) -> FactorModel:
    """The generator of ``data``'s shapes as a function of (style row, pose row).

    Raises
    ------
    InputError
        The file stores no generating factors: the message names the file, what is missing
        (the ``factors/`` fields, ``linear_model/`` or ``smal_model/`` group) and the fix.
    """
    if data.attrs.get("generator") == TUBES_GENERATOR:
        need = ["style_length", "style_radius", "style_ellipticity", "pose_bend_1"]
        missing = [f"factors/{n}" for n in need if n not in data.factors]
        if missing or "n_rings" not in data.attrs.get("parameters", {}):
            raise InputError(
                f"{data.path}: a synthetic tubes file without {missing or 'its parameters'}; "
                "rebuild it with data_prep/synthetic.py."
            )
        impl, family = _Tubes(data), "synthetic_tubes"
    elif _has_group(data, LINEAR_GROUP):
        impl, family = _Linear(data), "linear_model"
    elif has_smal_model(data.path):
        impl, family = _SMAL(data), "smal"
    else:
        found = sorted(data.factors) or "none"
        raise InputError(
            f"{data.path}: no generating factors to build a ground truth from (factors/ fields "
            f"found: {found}; missing: the '{LINEAR_GROUP}/' group with factors/identity_weights "
            f"+ factors/expression_weights (ICT-FaceKit), the '{SMAL_GROUP}/' group with "
            f"factors/betas + factors/pose (SMAL), or the synthetic generator's factors/style_* "
            "+ factors/pose_*). Fix: evaluate on a dataset made by data_prep/synthetic.py, "
            "data_prep/ict_facekit.py or data_prep/smal.py (re-run with --overwrite for files "
            "made before they stored their model), or pass data_path=<such a file>.h5; "
            "without factors only the single-pair run (app.style, app.pose) is available."
        )
    model = FactorModel(family, data, impl)
    model.check(int(data.rows("test")[0]) if "test" in data.splits else 0)
    return model


def _has_group(data: RunData, group: str) -> bool:
    import h5py

    with h5py.File(data.path, "r") as f:
        return group in f
