"""Style transfer against exact ground truth, beside the trivial alternatives.

For a dataset that stores its generating factors (:mod:`.ground_truth`: synthetic tubes,
ICT-FaceKit's linear model, SMAL) a *triple* (pose row p, style row s, truth) has the exact
ground truth ``G(style of s, pose of p)``. Eq. 8 gets the style's eigenvalues and the pose's
vertices; its result ``D(v*)`` is compared (mean squared vertex distance, as Table 1) with

* the pose input ``X_p`` and its reconstruction ``D(E(X_p))`` (ignore the style; ``w → ∞``),
* ``D(π(λ_s))``, shape from the style's spectrum alone (ignore the pose),
* NN by spectrum: the training shape whose spectrum is nearest ``λ_s`` (Table 1's NN),

with per-triple win counts, and with ``D(E(truth))``, the autoencoder's own error on the
answer (no method through this decoder can be expected below it).

Signal. A triple can only show a transfer if the two parts it transfers are large against
that error: the *pose signal* ``‖truth − X_s‖²`` (what ignoring the pose costs at best) and
the *style signal* ``‖truth − X_p‖²`` (what ignoring the style costs). Both are reported,
with their ratios to the ``D(E(truth))`` error. ``select="signal"`` draws ``candidates``
times more random pairs than asked and keeps the ``n`` with the largest
``min(pose signal, style signal)`` — on ICT these are the extreme expressions and distinct
identities; ``select="random"`` keeps the first ``n``. Donors come from ``splits`` (several
allowed, e.g. ``test`` and ``ood_identity`` for identities in and out of the training
spread); a pair needs two rows whose truth differs from both donors, and no pair is drawn
twice.

Spectral distances Σ|Δλ|/λ to the style spectrum: of the pose shape, of ``ρ(v*)``, of the
FEM spectrum of ``D(v*)`` and of the truth's own FEM spectrum (how far an exact answer is
from the style's spectrum: the pose changes the spectrum a little too).

:func:`w_curve` repeats the transfer over weights w on the same triples (the trade-off
between the spectral term and the proximity to the pose code).
"""

from __future__ import annotations

import logging

import numpy as np
import torch

from spec2shape.apps.ground_truth import FactorModel, factor_model
from spec2shape.apps.shape_from_spectrum import decode_spectrum, recomputed_spectrum, spectral_error
from spec2shape.apps.style_transfer import style_transfer
from spec2shape.errors import InputError
from spec2shape.evaluation.baselines import nearest_neighbor_spectrum
from spec2shape.runs.inputs import RunData

log = logging.getLogger(__name__)

__all__ = ["BASELINES", "Triples", "draw_triples", "evaluate_style_transfer", "summarise"]
__all__ += ["w_curve"]

# Shapes every result is compared with (name -> what it ignores), in the report's order.
BASELINES = {
    "pose_input": "the style",
    "pose_reconstruction": "the style",
    "shape_from_spectrum": "the pose",
    "nn_baseline": "the pose",
}
SELECTIONS = ("signal", "random")


def _mse(a, b) -> np.ndarray:
    """Mean squared vertex distance over the last two axes (broadcast over leading ones)."""
    return ((np.asarray(a) - np.asarray(b)) ** 2).sum(axis=-1).mean(axis=-1)


class Triples:
    """(style row, pose row, ground truth) triples with the shapes every number needs.

    Attributes
    ----------
    style, pose : (T,) int64 file rows
    truth : (T, n, 3) float64
    pose_signal, style_signal : (T,) float64, ‖truth − X_s‖², ‖truth − X_p‖²
    """

    def __init__(self, fm: FactorModel, style, pose):
        data = fm.data
        self.style = np.asarray(style, dtype=np.int64)
        self.pose = np.asarray(pose, dtype=np.int64)
        self.truth = np.stack([fm.shape(s, p) for s, p in zip(self.style, self.pose, strict=True)])
        self.pose_signal = _mse(self.truth, data.vertices[self.style])
        self.style_signal = _mse(self.truth, data.vertices[self.pose])

    def __len__(self) -> int:
        return int(self.style.size)


def draw_triples(
    fm: FactorModel,
    n: int,
    splits=("test",),
    seed: int = 0,
    select: str = "signal",
    candidates: int = 10,
) -> Triples:
    """``n`` (style, pose) triples from the rows of ``splits`` (module docstring).

    Raises
    ------
    ValueError
        Unknown ``select``, or fewer than ``n`` usable pairs among the drawn candidates.
    """
    if select not in SELECTIONS:
        raise InputError(f"select must be one of {SELECTIONS}, got {select!r}.")
    data = fm.data
    splits = [splits] if isinstance(splits, str) else list(splits)
    rows = np.concatenate([data.rows(s) for s in splits])
    rng = np.random.default_rng(seed)
    n_draw = n * (candidates if select == "signal" else 1)
    pairs = rng.choice(rows, size=(2 * n_draw + 10, 2))
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    _, first = np.unique(pairs, axis=0, return_index=True)  # distinct pairs, in draw order
    pairs = pairs[np.sort(first)][: 2 * n_draw]
    cand = Triples(fm, pairs[:, 0], pairs[:, 1])
    scale = np.mean(data.vertices[rows] ** 2)
    usable = np.flatnonzero(np.minimum(cand.pose_signal, cand.style_signal) > 1e-10 * scale)
    if usable.size < n:
        raise InputError(
            f"{data.path}: only {usable.size} of {len(pairs)} drawn pairs from {splits} differ in "
            f"both style and pose; ask for fewer than {n} triples or add splits."
        )
    if select == "signal":
        usable = usable[:n_draw]
        order = np.argsort(-np.minimum(cand.pose_signal, cand.style_signal)[usable], kind="stable")
        keep = np.sort(usable[order[:n]])
    else:
        keep = usable[:n]
    return Triples(fm, cand.style[keep], cand.pose[keep])


def _summary(values: np.ndarray) -> dict:
    v = np.asarray(values, dtype=np.float64)
    return {
        "mean": float(np.nanmean(v)),
        "std": float(np.nanstd(v)),
        "median": float(np.nanmedian(v)),
    }


def _baselines(model, data: RunData, t: Triples) -> dict[str, np.ndarray]:
    """(T, n, 3) shape of every baseline, and the autoencoder's reconstruction of the truth."""
    k = int(model.hparams.k)
    train = data.rows("train")
    lam = data.evals[t.style, :k]
    nn = np.asarray(nearest_neighbor_spectrum(data.evals[train, :k], lam))
    with torch.no_grad():
        pose_rec = model.decode(model.encode(torch.as_tensor(data.vertices[t.pose]).float()))
        truth_rec = model.decode(model.encode(torch.as_tensor(t.truth).float()))
    return {
        "pose_input": data.vertices[t.pose],
        "pose_reconstruction": pose_rec.double().numpy(),
        "shape_from_spectrum": decode_spectrum(model, lam),
        "nn_baseline": data.vertices[train[nn]],
        "autoencoder_limit": truth_rec.double().numpy(),
    }


def evaluate_style_transfer(
    model,
    data: RunData,
    n_pairs: int = 50,
    seed: int = 0,
    splits=("test",),
    select: str = "signal",
    fem: bool = True,
    triples: Triples | None = None,
    **options,
) -> dict:
    """Eq. 8 over ``n_pairs`` triples with exact ground truth, beside the baselines.

    Parameters
    ----------
    model : SpectralAutoencoder (mesh model with ρ, eval mode)
    data : RunData of a dataset with generating factors (:func:`.ground_truth.factor_model`)
    n_pairs, seed, splits, select
        The triples (:func:`draw_triples`); ignored when ``triples`` is given.
    fem : bool
        Recompute the cubic-FEM spectra of the results and truths (slower).
    triples : Triples, optional
    **options
        Passed to :func:`~spec2shape.apps.style_transfer.style_transfer` (w, steps, lr, tol, …).

    Returns
    -------
    dict with ``triples`` ((T, 2) style, pose rows), ``result`` ((T, n, 3) D(v*)), ``truth``,
    ``per_triple`` (name → (T,) arrays: ``shape_error/<result|baseline>``,
    ``signal/{pose,style}``, ``spectral_distance/*``, ``steps``, ``final_objective``),
    ``stop`` ((T,) str), and ``summary`` (means ± std, medians, win counts, signal ratios,
    stop reasons). Shape errors are in the file's squared length unit.
    """
    fm = factor_model(data)
    t = triples if triples is not None else draw_triples(fm, n_pairs, splits, seed, select)
    k = int(model.hparams.k)
    lam = data.evals[t.style, :k]
    shapes = _baselines(model, data, t)
    out = style_transfer(model, lam, data.vertices[t.pose], **options)
    per = {"shape_error/result": _mse(out.vertices, t.truth)}
    for name, x in shapes.items():
        per[f"shape_error/{name}"] = _mse(x, t.truth)
    per["signal/pose"] = t.pose_signal
    per["signal/style"] = t.style_signal
    per["result_to_style_shape"] = _mse(out.vertices, data.vertices[t.style])
    per["spectral_distance/pose"] = np.asarray(
        [spectral_error(data.evals[p, :k], lam[i]) for i, p in enumerate(t.pose)]
    )
    per["spectral_distance/result_rho"] = np.asarray(
        [spectral_error(out.rho[i], lam[i]) for i in range(len(t))]
    )
    if fem:
        per["spectral_distance/result_fem"] = _fem_distances(data, out.vertices, lam)
        per["spectral_distance/truth_fem"] = _fem_distances(data, t.truth, lam)
    per["steps"] = np.asarray(out.steps, dtype=np.float64)
    per["final_objective"] = np.asarray(out.final_objective, dtype=np.float64)
    return {
        "family": fm.family,
        "triples": np.stack([t.style, t.pose], axis=1),
        "result": out.vertices,
        "truth": t.truth,
        "baseline_shapes": shapes,
        "per_triple": per,
        "stop": np.asarray(out.stop),
        "summary": summarise(per, np.asarray(out.stop)),
    }


def _fem_distances(data: RunData, vertices: np.ndarray, lam: np.ndarray) -> np.ndarray:
    k = lam.shape[1]
    spectra = [recomputed_spectrum(v, data.faces, k, data.settings) for v in vertices]
    return np.asarray(
        [np.nan if s is None else spectral_error(s, lam[i]) for i, s in enumerate(spectra)]
    )


def summarise(per: dict[str, np.ndarray], stop: np.ndarray) -> dict:
    """Means ± std, medians, win counts of the result against every baseline, signal ratios."""
    n = int(per["shape_error/result"].size)
    summary = {name: _summary(v) for name, v in per.items()}
    result = per["shape_error/result"]
    summary["n_triples"] = n
    summary["wins"] = {name: int((result < per[f"shape_error/{name}"]).sum()) for name in BASELINES}
    summary["wins"]["all_baselines"] = int(
        np.all([result < per[f"shape_error/{name}"] for name in BASELINES], axis=0).sum()
    )
    summary["closer_to_truth_than_to_style_shape"] = int(
        (result < per["result_to_style_shape"]).sum()
    )
    limit = per["shape_error/autoencoder_limit"]
    summary["signal_over_autoencoder_error"] = {
        "pose": float(np.mean(per["signal/pose"]) / np.mean(limit)),
        "style": float(np.mean(per["signal/style"]) / np.mean(limit)),
    }
    reasons, counts = np.unique(stop, return_counts=True)
    summary["stop"] = {str(r): int(c) for r, c in zip(reasons, counts, strict=True)}
    return summary


def w_curve(model, data: RunData, triples: Triples, ws, fem: bool = True, **options) -> dict:
    """The w trade-off on fixed triples: error to the truth and spectral distance per w.

    Returns
    -------
    dict with ``w`` (W,) and, per quantity (``shape_error``, ``spectral_distance_rho``,
    ``spectral_distance_fem`` when ``fem``, ``wins_shape_from_spectrum``,
    ``wins_pose_input``, ``steps``), (W,) means (and ``*_std`` for the errors).
    """
    rows = []
    for w in ws:
        ev = evaluate_style_transfer(model, data, triples=triples, fem=fem, w=float(w), **options)
        per, s = ev["per_triple"], ev["summary"]
        row = {
            "w": float(w),
            "shape_error": s["shape_error/result"]["mean"],
            "shape_error_std": s["shape_error/result"]["std"],
            "spectral_distance_rho": s["spectral_distance/result_rho"]["mean"],
            "wins_shape_from_spectrum": s["wins"]["shape_from_spectrum"],
            "wins_pose_input": s["wins"]["pose_input"],
            "steps": float(np.mean(per["steps"])),
        }
        if fem:
            row["spectral_distance_fem"] = s["spectral_distance/result_fem"]["mean"]
        rows.append(row)
        log.info("w curve: %s", row)
    return {key: np.asarray([r[key] for r in rows]) for key in rows[0]}
