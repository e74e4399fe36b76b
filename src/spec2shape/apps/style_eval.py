"""Quantitative style transfer on the synthetic tubes, whose style and pose are known.

Every synthetic shape is the generator's ``tube_vertices(style, pose)`` with the factors
stored in the dataset file (``factors/style_*``, ``factors/pose_*``; see
:mod:`spec2shape.sources.synthetic.tubes`). For a pair (style donor ``s``, pose donor
``p``) of test shapes with different styles the ground truth of style transfer is therefore
exact: the generator's tube with ``s``'s style in ``p``'s pose, in the training
connectivity. :func:`evaluate_style_transfer` runs Eq. 8 (style given by ``s``'s
eigenvalues only, pose by ``p``'s vertices) over random pairs and reports the shape error
(mean squared vertex distance, as Table 1) of

* the result ``D(v*)``,
* the pose input itself (what one gets by ignoring the style),
* the NN baseline: the training shape whose spectrum is nearest the style spectrum
  (Table 1's NN; it ignores the pose),
* ``D(π(λ_style))``, shape from spectrum alone (ignores the pose as well),

and the spectral distances (Σ|Δλ|/λ) from the style spectrum to the pose shape's, to
``ρ(v*)`` and to the FEM spectrum of ``D(v*)``.
"""

from __future__ import annotations

import logging

import numpy as np

from spec2shape.errors import InputError
from spec2shape.evaluation.baselines import nearest_neighbor_spectrum
from spec2shape.sources.synthetic.tubes import TubePose, TubeStyle, tube_vertices

from ..runs.inputs import RunData
from .shape_from_spectrum import decode_spectrum, recomputed_spectrum, spectral_error
from .style_transfer import style_transfer

log = logging.getLogger(__name__)

__all__ = ["evaluate_style_transfer", "synthetic_tube", "tube_factors"]

GENERATOR = "spec2shape.sources.synthetic.prepare_synthetic"


def tube_factors(data: RunData, row: int) -> tuple[TubeStyle, TubePose]:
    """The generator's style and pose of dataset row ``row``."""
    f = data.factors
    need = ["style_length", "style_radius", "style_ellipticity"]
    missing = [name for name in need if name not in f]
    if missing or data.attrs.get("generator") != GENERATOR:
        raise InputError(
            f"{data.path}: not a synthetic tubes dataset with stored factors (missing "
            f"{missing or 'generator attribute ' + GENERATOR}); the quantitative style-transfer "
            "evaluation needs data=synthetic."
        )
    n_profile = len([name for name in f if name.startswith("style_profile_")])
    n_joints = len([name for name in f if name.startswith("pose_bend_")])
    style = TubeStyle(
        float(f["style_length"][row]),
        float(f["style_radius"][row]),
        float(f["style_ellipticity"][row]),
        tuple(float(f[f"style_profile_{m + 1}"][row]) for m in range(n_profile)),
    )
    pose = TubePose(
        tuple(float(f[f"pose_bend_{j + 1}"][row]) for j in range(n_joints)),
        tuple(float(f[f"pose_azimuth_{j + 1}"][row]) for j in range(n_joints)),
    )
    return style, pose


def synthetic_tube(data: RunData, style_row: int, pose_row: int) -> np.ndarray:
    """Generator's tube with ``style_row``'s style in ``pose_row``'s pose, (n, 3) float64."""
    params = data.attrs.get("parameters", {})
    style, _ = tube_factors(data, style_row)
    _, pose = tube_factors(data, pose_row)
    return tube_vertices(
        style,
        pose,
        int(params["n_rings"]),
        int(params["n_around"]),
        params.get("variant", "closed") == "closed",
    )


def _check_generator(data: RunData, row: int) -> None:
    """The regenerated shape of a row must be the stored one (same generator version)."""
    regenerated = synthetic_tube(data, row, row)
    gap = float(np.abs(regenerated - data.vertices[row]).max())
    if gap > 1e-4 * float(np.abs(data.vertices[row]).max()):
        raise InputError(
            f"{data.path}: the generator no longer reproduces row {row} (max gap {gap:.3g}); "
            "the file was written by another version of the synthetic generator: rebuild it "
            "with data_prep/synthetic.py."
        )


def _mse(a: np.ndarray, b: np.ndarray) -> float:
    return float(((np.asarray(a) - np.asarray(b)) ** 2).sum(axis=-1).mean())


def evaluate_style_transfer(
    model, data: RunData, n_pairs: int = 50, seed: int = 0, split: str = "test", **options
) -> dict:
    """Eq. 8 on ``n_pairs`` random (style, pose) pairs of distinct styles with exact ground truth.

    Parameters
    ----------
    model : SpectralAutoencoder (mesh model, eval mode)
    data : RunData of a synthetic tubes dataset
    n_pairs : int
    seed : int
        Seed of the pair draw.
    split : str
        Split the donors come from.
    **options
        Passed to :func:`~spec2shape.apps.style_transfer.style_transfer` (w, steps, lr, ...).

    Returns
    -------
    dict with ``pairs`` ((n_pairs, 2) rows), per-pair arrays under ``per_pair`` and their
    means ± std under ``summary``.
    """
    rows = data.rows(split)
    styles = data.labels["style"]
    rng = np.random.default_rng(seed)
    pairs = []
    while len(pairs) < n_pairs:
        s, p = rng.choice(rows, size=2, replace=False)
        if styles[s] != styles[p]:
            pairs.append((int(s), int(p)))
    _check_generator(data, pairs[0][0])
    k = int(model.hparams.k)
    train_rows = data.rows("train")
    nn = nearest_neighbor_spectrum(data.evals[train_rows], data.evals[[s for s, _ in pairs]])
    keys = ("result", "pose_input", "nn_baseline", "shape_from_spectrum")
    err = {key: [] for key in keys}
    spec = {key: [] for key in ("pose", "result_rho", "result_fem")}
    styles_lam = data.evals[[s for s, _ in pairs], :k]
    poses = data.vertices[[p for _, p in pairs]]
    out = style_transfer(model, styles_lam, poses, **options)  # all pairs in one batch
    sfs = decode_spectrum(model, styles_lam)
    for i, ((s, p), j) in enumerate(zip(pairs, nn.tolist(), strict=True)):
        truth = synthetic_tube(data, s, p)
        lam = styles_lam[i]
        fem = recomputed_spectrum(out.vertices[i], data.faces, k, data.order, data.normalize)
        err["result"].append(_mse(out.vertices[i], truth))
        err["pose_input"].append(_mse(data.vertices[p], truth))
        err["nn_baseline"].append(_mse(data.vertices[train_rows[j]], truth))
        err["shape_from_spectrum"].append(_mse(sfs[i], truth))
        spec["pose"].append(spectral_error(data.evals[p, :k], lam))
        spec["result_rho"].append(spectral_error(out.rho[i], lam))
        spec["result_fem"].append(np.nan if fem is None else spectral_error(fem, lam))
    per_pair = {f"shape_error/{key}": np.asarray(v) for key, v in err.items()}
    per_pair.update({f"spectral_distance/{key}": np.asarray(v) for key, v in spec.items()})
    summary = {
        name: {
            "mean": float(np.nanmean(v)),
            "std": float(np.nanstd(v)),
            "median": float(np.nanmedian(v)),
        }
        for name, v in per_pair.items()
    }
    wins = float(np.mean(per_pair["shape_error/result"] < per_pair["shape_error/pose_input"]))
    summary["fraction_result_better_than_pose_input"] = wins
    return {"pairs": np.asarray(pairs), "per_pair": per_pair, "summary": summary}
