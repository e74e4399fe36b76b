"""The SMAL body model (Zuffi et al., CVPR 2017): reading its pickle and posing it.

The one home of the model that both the SMAL source (:mod:`spec2shape.sources.smal`, which
samples and prepares animals) and the SMAL parametric latent
(:mod:`spec2shape.models.components.smal`, through :mod:`spec2shape.data.smal_model`) use.

The model file ``smal_CVPR2017.pkl`` is a Python-2 pickle of SMPL layout whose arrays are
chumpy objects. It is read here without chumpy: :class:`ChumpyFreeUnpickler` resolves every
``chumpy.*`` class to a stand-in that keeps the pickled state, and the stand-ins are then
replaced by the numpy array they hold (chumpy's plain ``Ch`` stores its value in the state
entry ``x``). Keys used (shapes for the released model):

* ``v_template`` (3889, 3), ``f`` (7774, 3): template mesh (closed, genus 0);
* ``shapedirs`` (3889, 3, 41): linear shape space, ``v = v_template + shapedirs · β``;
* ``posedirs`` (3889, 3, 288), optional: pose-corrective blend shapes driven by the 32
  non-root joints' ``R_j − I`` (9 entries each);
* ``J_regressor`` (33, 3889), scipy sparse or dense: joint locations ``J = J_regressor · v``;
* ``weights`` (3889, 33): skinning weights; ``kintree_table`` (2, 33): row 0 parent id,
  row 1 joint id (the root's parent is an out-of-range id such as 2³²−1).

``smal_CVPR2017_data.pkl`` holds the shape-space Gaussians of the five families the model
was learnt from (``cluster_means`` (5, 41), ``cluster_cov`` (5, 41, 41)).

Posing is linear blend skinning (:func:`lbs`: Rodrigues' formula and the kinematic chain,
the torch implementation of :mod:`spec2shape.geometry.skinning` evaluated in float64).
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from spec2shape.errors import InputError, MissingFileError

__all__ = [
    "SMAL_SOURCE",
    "ChumpyFreeUnpickler",
    "load_pickle",
    "SMALModel",
    "load_smal_model",
    "load_smal_families",
    "rodrigues",
    "lbs",
]

SMAL_SOURCE = (
    "smal_CVPR2017.pkl and smal_CVPR2017_data.pkl from the SMAL model download "
    "(https://smal.is.tue.mpg.de, registration required; licence: research only)"
)


# --------------------------------------------------------------------------------------------
# chumpy-free unpickling
# --------------------------------------------------------------------------------------------


class _PickledState:
    """Stand-in for an unavailable class: keeps the state pickle hands to ``__setstate__``."""

    _origin = "?"

    def __new__(cls, *args, **kwargs):
        obj = super().__new__(cls)
        obj.state = None
        return obj

    def __setstate__(self, state):
        self.state = state


class _ChumpyStandIn(_PickledState):
    _origin = "chumpy"


class _SparseStandIn(_PickledState):
    _origin = "scipy.sparse"


class ChumpyFreeUnpickler(pickle.Unpickler):
    """Unpickler that needs neither chumpy nor the pickling scipy version.

    ``chumpy.*`` classes and scipy's CSC/CSR matrix classes (whose module paths changed
    across scipy versions) become stand-ins recording their pickled state; :func:`load_pickle`
    turns them into numpy arrays / scipy matrices.
    """

    _SPARSE = {"csc_matrix": "csc", "csr_matrix": "csr", "csc_array": "csc", "csr_array": "csr"}

    def find_class(self, module: str, name: str):
        if module == "chumpy" or module.startswith("chumpy."):
            return type(name, (_ChumpyStandIn,), {"_origin": f"{module}.{name}"})
        if module.startswith("scipy.sparse") and name in self._SPARSE:
            return type(name, (_SparseStandIn,), {"_origin": self._SPARSE[name]})
        return super().find_class(module, name)


def _resolve(obj, where: str):
    """Replace stand-ins inside ``obj`` (dicts, lists, tuples) by arrays / sparse matrices."""
    if isinstance(obj, dict):
        return {k: _resolve(v, f"{where}[{k!r}]") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_resolve(v, f"{where}[{i}]") for i, v in enumerate(obj))
    if isinstance(obj, _ChumpyStandIn):
        state = obj.state if isinstance(obj.state, dict) else {}
        if "x" not in state:
            raise InputError(
                f"{where}: a pickled {obj._origin} object without a stored value 'x' (state "
                f"keys {sorted(state)}); only plain chumpy.Ch arrays can be read without "
                "chumpy. Re-export the model with numpy arrays."
            )
        return np.asarray(_resolve(state["x"], where))
    if isinstance(obj, _SparseStandIn):
        state = obj.state if isinstance(obj.state, dict) else {}
        try:
            parts = (state["data"], state["indices"], state["indptr"])
            shape = tuple(state.get("_shape", state.get("shape")))
        except (KeyError, TypeError) as err:
            raise InputError(
                f"{where}: unreadable pickled sparse matrix (state keys {sorted(state)})"
            ) from err
        cls = sp.csc_matrix if obj._origin == "csc" else sp.csr_matrix
        return cls(parts, shape=shape)
    return obj


def load_pickle(path: str | Path):
    """Unpickle a (possibly Python-2, chumpy-holding) file without importing chumpy.

    Returns
    -------
    object
        The unpickled object with chumpy arrays as ``numpy.ndarray`` and sparse matrices as
        scipy CSC/CSR matrices.
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"{path} does not exist; expected {SMAL_SOURCE}")
    with open(path, "rb") as fh:
        try:
            # latin1 decodes Python 2 str payloads, including numpy array buffers.
            obj = ChumpyFreeUnpickler(fh, encoding="latin1").load()
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError) as err:
            raise InputError(f"{path}: not a readable pickle ({err})") from err
    return _resolve(obj, str(path))


# --------------------------------------------------------------------------------------------
# model
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SMALModel:
    """An SMPL-layout linear blend skinning model.

    Attributes
    ----------
    v_template : ndarray, float64, shape (n, 3)
    faces : ndarray, int64, shape (m, 3)
    shapedirs : ndarray, float64, shape (n, 3, n_betas)
    posedirs : ndarray, float64, shape (n, 3, 9 * (J - 1)) or None
    J_regressor : ndarray, float64, shape (J, n)
    weights : ndarray, float64, shape (n, J)
    parents : ndarray, int64, shape (J,)
        Parent joint of each joint, -1 for the root.
    """

    v_template: np.ndarray
    faces: np.ndarray
    shapedirs: np.ndarray
    posedirs: np.ndarray | None
    J_regressor: np.ndarray
    weights: np.ndarray
    parents: np.ndarray

    @property
    def n_joints(self) -> int:
        return int(self.parents.shape[0])

    @property
    def n_betas(self) -> int:
        return int(self.shapedirs.shape[2])


def _parents_from_kintree(kintree: np.ndarray, where: str) -> np.ndarray:
    """Parent column of every joint from a (2, J) kinematic tree table; validates the tree."""
    kintree = np.asarray(kintree).astype(np.int64)
    if kintree.ndim != 2 or kintree.shape[0] != 2:
        raise InputError(f"{where}: kintree_table must have shape (2, J), found {kintree.shape}")
    col_of = {int(j): c for c, j in enumerate(kintree[1])}
    parents = np.array([col_of.get(int(p), -1) for p in kintree[0]], dtype=np.int64)
    roots = np.flatnonzero(parents < 0)
    if roots.size != 1:
        raise InputError(
            f"{where}: kintree_table must have exactly one root, found "
            f"{roots.size} joints without a valid parent"
        )
    for j in range(parents.size):  # every chain must reach the root within J steps
        k, steps = j, 0
        while parents[k] >= 0 and steps <= parents.size:
            k, steps = parents[k], steps + 1
        if steps > parents.size:
            raise InputError(f"{where}: kintree_table has a cycle through joint {j}")
    return parents


def load_smal_model(path: str | Path) -> SMALModel:
    """Read ``smal_CVPR2017.pkl`` (or any SMPL-layout model pickle) without chumpy.

    Raises
    ------
    ValueError
        Missing keys or inconsistent array shapes (the message names key and shapes).
    """
    data = load_pickle(path)
    where = str(path)
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected a dict of model arrays, found {type(data).__name__}")
    required = ("v_template", "f", "shapedirs", "J_regressor", "weights", "kintree_table")
    missing = [k for k in required if k not in data]
    if missing:
        raise InputError(
            f"{where}: keys {missing} missing (found {sorted(data)}); expected "
            f"the SMAL model file {SMAL_SOURCE}"
        )
    v = np.asarray(data["v_template"], dtype=np.float64)
    n = v.shape[0]
    faces = np.asarray(data["f"]).astype(np.int64)
    shapedirs = np.asarray(data["shapedirs"], dtype=np.float64)
    reg = data["J_regressor"]
    reg = np.asarray(reg.toarray() if sp.issparse(reg) else reg, dtype=np.float64)
    weights = np.asarray(data["weights"], dtype=np.float64)
    parents = _parents_from_kintree(data["kintree_table"], f"{where}: kintree_table")
    J = parents.size
    checks = [
        ("v_template", v.shape, v.ndim == 2 and v.shape[1] == 3, "(n, 3)"),
        (
            "f",
            faces.shape,
            faces.ndim == 2 and faces.shape[1] == 3 and faces.min() >= 0 and faces.max() < n,
            f"(m, 3) with indices in [0, {n})",
        ),
        (
            "shapedirs",
            shapedirs.shape,
            shapedirs.ndim == 3 and shapedirs.shape[:2] == (n, 3),
            f"({n}, 3, n_betas)",
        ),
        ("J_regressor", reg.shape, reg.shape == (J, n), f"({J}, {n})"),
        ("weights", weights.shape, weights.shape == (n, J), f"({n}, {J})"),
    ]
    posedirs = None
    if data.get("posedirs") is not None:
        posedirs = np.asarray(data["posedirs"], dtype=np.float64)
        checks.append(
            (
                "posedirs",
                posedirs.shape,
                posedirs.shape == (n, 3, 9 * (J - 1)),
                f"({n}, 3, {9 * (J - 1)})",
            )
        )
    for key, shape, ok, expected in checks:
        if not ok:
            raise InputError(f"{where}: {key} has shape {shape}, expected {expected}")
    return SMALModel(v, faces, shapedirs, posedirs, reg, weights, parents)


def load_smal_families(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Family shape Gaussians of ``smal_CVPR2017_data.pkl``.

    Returns
    -------
    means : ndarray, float64, shape (F, n_betas)
    covs : ndarray, float64, shape (F, n_betas, n_betas)
    """
    data = load_pickle(path)
    if not isinstance(data, dict) or not {"cluster_means", "cluster_cov"} <= set(data):
        found = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise InputError(
            f"{path}: expected keys 'cluster_means' and 'cluster_cov' (found "
            f"{found}); expected {SMAL_SOURCE}"
        )
    means = np.stack([np.asarray(m, dtype=np.float64).ravel() for m in data["cluster_means"]])
    covs = np.stack([np.asarray(c, dtype=np.float64) for c in data["cluster_cov"]])
    F, nb = means.shape
    if covs.shape != (F, nb, nb):
        raise InputError(
            f"{path}: cluster_cov has shape {covs.shape}, expected {(F, nb, nb)} "
            f"to match cluster_means {means.shape}"
        )
    return means, covs


# --------------------------------------------------------------------------------------------
# skinning
# --------------------------------------------------------------------------------------------


def rodrigues(rotvec) -> np.ndarray:
    """Rotation matrices of axis-angle vectors (Rodrigues' formula), numpy in and out.

    Evaluated by :func:`spec2shape.geometry.skinning.rodrigues` in float64.

    Parameters
    ----------
    rotvec : array_like, shape (..., 3)
        Axis × angle (radians).

    Returns
    -------
    ndarray, float64, shape (..., 3, 3)
    """
    import torch

    from spec2shape.geometry.skinning import rodrigues as rodrigues_torch

    r = torch.as_tensor(np.asarray(rotvec, dtype=np.float64))
    return rodrigues_torch(r).numpy()


def lbs(model: SMALModel, betas, pose) -> np.ndarray:
    """Posed vertices of the model (SMPL-style linear blend skinning), numpy in and out.

    The maths (shape blend, joint regression, pose correctives, kinematic chain, skinning)
    is :func:`spec2shape.geometry.skinning.blend_skinning`, evaluated here in float64.

    Parameters
    ----------
    model : SMALModel
    betas : array_like, shape (b,), b <= model.n_betas
    pose : array_like, shape (J, 3)
        Axis-angle rotation of every joint relative to its parent (radians).

    Returns
    -------
    ndarray, float64, shape (n, 3)
    """
    import torch

    from spec2shape.geometry.skinning import blend_skinning

    betas = np.asarray(betas, dtype=np.float64).ravel()
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (model.n_joints, 3):
        raise InputError(f"lbs: pose must have shape ({model.n_joints}, 3), found {pose.shape}")
    arrays = [
        torch.as_tensor(a) if a is not None else None
        for a in (model.v_template, model.shapedirs, model.posedirs)
    ]
    v = blend_skinning(
        *arrays,
        torch.as_tensor(model.J_regressor),
        torch.as_tensor(model.weights),
        model.parents.tolist(),
        torch.as_tensor(betas)[None],
        torch.as_tensor(pose)[None],
    )
    return v[0].numpy()
