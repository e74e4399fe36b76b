"""The headline of a tested model: D(π(λ)) beside the baselines it has to beat, with units.

Used by both drivers that test a model (``training.train`` after fitting and ``src/eval.py``),
so a user reads the same closing lines, in the same units, whichever produced them. E.g. a
20-epoch run on the tests' 24 spheres (README, "What a run ends with")::

    test metrics:
      shape from spectrum, test split (4 shapes), mean squared vertex error in m²:
        ours D(π(λ))         0.03751
        training mean shape  0.03803
        NN by spectrum       0.0003514   ← best
        ridge λ → X          0.0007419
      ours does not beat NN by spectrum (0.0003514 m² < 0.03751 m²): answering with the
      training shape of the nearest spectrum does better; ridge λ → X (0.0007419 m²) beats
      it too.
      spectrum from shape ρ(E(X)): Σ_i |λ̂_i − λ_i| / λ_i = 3.57 (unit-free)

(the sentence is one line in the log).

The baselines are :class:`~spec2shape.evaluation.baselines.ShapeFromSpectrumBaselines`
(Table 1's rows: the training mean shape, the training shape of the nearest spectrum, ridge
regression λ → X), scored with the model's own ``reconstruction_error`` — the metric of
``test/sfs_error`` and ``val/sfs_error`` (mesh models: mean squared vertex error, in the
dataset's ``length_unit``²; point-cloud models: their symmetric Chamfer distance, in
``length_unit`` or ``length_unit``² when squared). :func:`baseline_errors` is the one place
that scores them; the closing lines (:func:`test_summary`) and the TensorBoard baselines
(:class:`~spec2shape.evaluation.callbacks.HeadlineBaselines`) both call it.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping

import torch

from spec2shape.data.batch import batch_shapes
from spec2shape.evaluation.baselines import BASELINE_LABELS, ShapeFromSpectrumBaselines

log = logging.getLogger(__name__)

__all__ = [
    "baseline_errors",
    "beat_sentence",
    "metric_unit",
    "nn_spectrum_test_error",
    "shape_error_table",
    "test_summary",
]

# Why a baseline that D(π(λ)) does not beat matters, said plainly ({how}: "better" or
# "as well").
_WHY = {
    "mean_shape": "answering every spectrum with the training mean shape does {how}, so the "
    "decoder has learnt nothing usable from λ",
    "nn_spectrum": "answering with the training shape of the nearest spectrum does {how}",
    "ridge": "a linear map of the eigenvalues (ridge regression, closed form, weight chosen "
    "on the validation split) does {how}, so the network adds nothing over a linear map",
}


def metric_unit(datamodule, model) -> tuple[str, str]:
    """``(what, unit)`` of the model's ``reconstruction_error`` (``sfs_error``).

    Mesh models (``recon="mse"``): the mean squared vertex error in ``length_unit``²;
    point-cloud models (``recon="chamfer"``): the symmetric Chamfer distance, in
    ``length_unit`` (or ``length_unit``² with ``chamfer_squared``).
    """
    unit = getattr(datamodule, "length_unit", None) or "data unit"
    hp = model.hparams
    if hp.get("recon", "mse") == "mse":
        return "mean squared vertex error", f"{unit}²"
    if hp.get("chamfer_squared", False):
        return "symmetric Chamfer distance (squared nearest-point distances)", f"{unit}²"
    return "symmetric Chamfer distance (nearest-point distances)", unit


def baseline_errors(
    datamodule,
    model,
    split: str = "test",
    baselines: ShapeFromSpectrumBaselines | None = None,
) -> dict[str, float]:
    """Each baseline's mean over split ``split``'s shapes of ``model.reconstruction_error``.

    Parameters
    ----------
    datamodule
        A :class:`~spec2shape.data.datamodules.SpectralDataModule` (its ``<split>_dataloader``
        gives the targets and spectra exactly as the model is scored on them).
    model
        Anything with ``hparams`` and ``reconstruction_error(pred, target) -> (B,)``.
    split : {"test", "val"}
    baselines : ShapeFromSpectrumBaselines, optional
        Already fitted (once per fit); default: fitted on ``datamodule`` now.

    Returns
    -------
    dict of str to float
        Row (``mean_shape``, ``nn_spectrum``, ``ridge`` when there is a validation split) →
        error; empty without the split, or when the baselines' shapes cannot be scored
        against its targets (mesh error on shapes of another vertex count).
    """
    try:
        loader = getattr(datamodule, f"{split}_dataloader")()
        if baselines is None:
            baselines = ShapeFromSpectrumBaselines.from_datamodule(datamodule)
    except (AttributeError, RuntimeError, ValueError) as err:
        log.warning("no shape-from-spectrum baselines on the %s split: %s", split, err)
        return {}
    mse = model.hparams.get("recon", "mse") == "mse"
    sums: dict[str, float] = {}
    count = 0
    with torch.no_grad():
        for batch in loader if isinstance(loader, Iterable) else []:
            x, _ = batch_shapes(batch)
            answers = baselines.predict(batch["evals"])
            for row, answer in answers.items():
                if answer.shape[-1] != x.shape[-1] or (mse and answer.shape != x.shape):
                    log.warning(
                        "no shape-from-spectrum baselines on the %s split: its shapes %s are "
                        "not those of the training split %s",
                        split,
                        tuple(x.shape[1:]),
                        tuple(answer.shape[1:]),
                    )
                    return {}
                error = model.reconstruction_error(answer.to(x), x)
                sums[row] = sums.get(row, 0.0) + float(error.double().sum())
            count += len(x)
    return {row: total / count for row, total in sums.items()} if count else {}


def _pair(a: float, b: float) -> tuple[str, str]:
    """``a`` and ``b`` printed with the fewest significant digits (>= 4) that tell them apart."""
    for digits in range(4, 10):
        sa, sb = f"{a:.{digits}g}", f"{b:.{digits}g}"
        if sa != sb:
            break
    return sa, sb


def beat_sentence(ours: float, baselines: Mapping[str, float], unit: str) -> str | None:
    """One plain sentence on how D(π(λ)) compares with the best baseline (None without any)."""
    finite = {row: v for row, v in baselines.items() if v is not None and v == v}
    if not finite or ours != ours:
        return None
    best = min(finite, key=finite.get)
    label, value = BASELINE_LABELS.get(best, best), finite[best]
    b, o = _pair(value, ours)
    if ours < value:
        return f"ours beats every baseline; the best of them is {label} ({o} {unit} < {b} {unit})."
    relation, how = ("<", "better") if value < ours else ("=", "as well")
    why = _WHY[best].format(how=how)
    others = [
        f"{BASELINE_LABELS.get(r, r)} ({_pair(v, ours)[0]} {unit})"
        for r, v in finite.items()
        if r != best and v < ours
    ]
    verb = "beats" if len(others) == 1 else "beat"
    also = f"; {' and '.join(others)} {verb} it too" if others else ""
    return f"ours does not beat {label} ({b} {unit} {relation} {o} {unit}): {why}{also}."


def shape_error_table(
    ours: float,
    baselines: Mapping[str, float],
    unit: str,
    what: str,
    split: str = "test",
    n_shapes: int | None = None,
    indent: str = "  ",
) -> list[str]:
    """The lines of the small table: ours and each baseline, the best marked."""
    shapes = f" ({n_shapes} shapes)" if n_shapes else ""
    rows = {"ours D(π(λ))": ours}
    rows.update({BASELINE_LABELS.get(r, r): v for r, v in baselines.items()})
    best = min(rows.values())
    width = max(map(len, rows))
    lines = [f"shape from spectrum, {split} split{shapes}, {what} in {unit}:"]
    for label, value in rows.items():
        mark = "   ← best" if value == best and len(rows) > 1 else ""
        lines.append(f"{indent}{label:<{width}}  {value:.4g}{mark}")
    return lines


def _n_shapes(datamodule, split: str) -> int | None:
    try:
        return int(datamodule.split_sizes[split])
    except (AttributeError, KeyError, TypeError, ValueError):
        return None


def test_summary(metrics: Mapping[str, float], datamodule, model) -> str:
    """The closing lines of a test: ours beside the baselines, in one table with the unit,
    and one sentence when ours does not beat the best of them.

    The baselines are ``metrics["test/baseline/<row>"]`` when a
    :class:`~spec2shape.evaluation.callbacks.HeadlineBaselines` logged them, else computed
    here (:func:`baseline_errors`; closed form, a fraction of a test epoch).
    """
    what, unit = metric_unit(datamodule, model)
    lines = ["test metrics:"]
    if "test/sfs_error" in metrics:
        ours = float(metrics["test/sfs_error"])
        logged = {
            row: float(metrics[f"test/baseline/{row}"])
            for row in BASELINE_LABELS
            if f"test/baseline/{row}" in metrics
        }
        baselines = logged or baseline_errors(datamodule, model, "test")
        n = _n_shapes(datamodule, "test")
        lines += ["  " + line for line in shape_error_table(ours, baselines, unit, what, "test", n)]
        sentence = beat_sentence(ours, baselines, unit)
        if sentence:
            lines.append("  " + sentence)
        if "ridge" not in baselines and baselines:
            lines.append("  (no ridge λ → X row: it needs a validation split to choose its weight)")
    if "test/spectrum_error" in metrics:
        lines.append(
            f"  spectrum from shape ρ(E(X)): Σ_i |λ̂_i − λ_i| / λ_i = "
            f"{metrics['test/spectrum_error']:.4g} (unit-free)"
        )
    return "\n".join(lines)


def nn_spectrum_test_error(datamodule, model) -> float | None:
    """``test/sfs_error``'s metric for Table 1's NN row: each test shape answered by the
    training shape whose spectrum is nearest (:func:`baseline_errors`); None without a test
    split or training shapes of the test shapes' kind."""
    return baseline_errors(datamodule, model, "test").get("nn_spectrum")
