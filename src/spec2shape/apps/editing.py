"""Spectrum editing: scale bands of eigenvalues, the input of ``D(π(μ))`` exploration.

An edit is a list of bands ``(start, stop, gain)`` over the 1-based eigenvalue indices
λ_start..λ_stop (inclusive, as the paper counts λ1..λk); each band multiplies its
eigenvalues by ``gain`` (> 0), bands applied in order, so overlapping bands multiply. The
paper's two named edits (Sec. 5, Fig. 8) are :func:`low_pass` — lower the first 12
eigenvalues — and :func:`band_pass` — raise the last 12.

A spectrum is non-decreasing; an edit can break that (lowering λ13..λ30 below λ12). What to
return then is a choice, ``order``: ``"sort"`` (default) re-sorts, so the result is again a
spectrum — index i then holds the i-th smallest edited value; ``"keep"`` returns the values
in edit order (what the user typed, e.g. one slider per eigenvalue); ``"error"`` refuses.

:func:`decode_edit` decodes an edit, ``D(π(μ))``, and reports ``ρ(E(D(π(μ))))`` against μ:
how much of the edit the decoder realised.

Is the edit honoured? :func:`check_edit` measures it on a spectrum of the result — the
cubic-FEM spectrum recomputed on the decoded mesh (exact) in the application, ``ρ`` in the
explorer (cheap) — against the same spectrum of the *unedited* decode ``D(π(λ))``, the
baseline that isolates the edit from the model's own error: per band the realised gain
``r = mean_band(s_edited / s_unedited)`` and the realised share of the requested change
``(r − 1) / (g − 1)``. The verdict is ``"honoured"`` for a share in [0.8, 1.2], ``"too weak"``
below, ``"overshoot"`` above, and ``"wrong direction"`` for a share ≤ 0 (the band moved the
other way, or not at all).

The decoder alone mostly does not honour an edit (``docs/applications.md``): ``D(π(μ))``
stays on the learnt shape space, whose spectra rarely include a band scaled on its own.
:func:`refine_edit` puts the exact spectrum in the loop. It starts at ``π(μ)``, refines the
code so that the decoded mesh's own FEM spectrum matches a target on all ``k`` eigenvalues —
the edited band *and* the unedited rest
(:func:`~spec2shape.baselines.latent_refinement.refine_latent`, on the decoder's manifold) —
and then, optionally, leaves the manifold with a small smooth vertex displacement
(:func:`~spec2shape.baselines.latent_refinement.correct_vertices`) where the manifold cannot
reach the target. The target is ``"relative"`` by default: the unedited decode's own
spectrum ``s(D(π(λ)))`` times ``μ / λ``, i.e. the edit applied to the shape the user sees,
which is what :func:`check_edit` measures; ``"absolute"`` targets ``μ`` itself (and so also
removes the model's own error on the unedited rest, which :func:`check_edit` then counts as
drift).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from spec2shape.errors import InputError

__all__ = ["Band", "BandCheck", "band_pass", "check_edit", "decode_edit", "edit_spectrum"]
__all__ += ["low_pass", "refine_edit", "rest_drift"]

ORDERS = ("sort", "keep", "error")
REFINE_TARGETS = ("relative", "absolute")
# Realised share of the requested change counted as honouring the edit.
HONOURED = (0.8, 1.2)


@dataclass(frozen=True)
class Band:
    """Multiply λ_start..λ_stop (1-based, inclusive) by ``gain``."""

    start: int
    stop: int
    gain: float

    def check(self, k: int) -> None:
        """Raise ``ValueError`` unless ``1 <= start <= stop <= k`` and ``gain > 0``."""
        if not (1 <= self.start <= self.stop <= k):
            raise InputError(
                f"band {self.start}..{self.stop}: indices are 1-based eigenvalue numbers and "
                f"need 1 <= start <= stop <= k = {k}."
            )
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise InputError(
                f"band {self.start}..{self.stop}: gain must be a finite number > 0 "
                f"(eigenvalues stay positive), got {self.gain}."
            )


def low_pass(k: int, n: int = 12, gain: float = 0.8) -> Band:
    """Lower the first ``n`` eigenvalues (the paper's low-pass edit): λ1..λn × gain."""
    return Band(1, min(n, k), gain)


def band_pass(k: int, n: int = 12, gain: float = 1.2) -> Band:
    """Raise the last ``n`` eigenvalues (the paper's band-pass edit): λ(k−n+1)..λk × gain."""
    return Band(max(1, k - n + 1), k, gain)


def edit_spectrum(
    evals: np.ndarray, bands: Iterable[Band | tuple], order: str = "sort"
) -> np.ndarray:
    """Apply band gains to spectra.

    Parameters
    ----------
    evals : (k,) or (B, k) float array
        Eigenvalues λ1..λk (non-decreasing along the last axis).
    bands : iterable of Band or (start, stop, gain)
        Applied in order; an empty edit returns a copy of ``evals``.
    order : {"sort", "keep", "error"}
        What to do when the edited values are no longer non-decreasing (module docstring).

    Returns
    -------
    ndarray, float64, same shape as ``evals``.
    """
    if order not in ORDERS:
        raise InputError(f"order must be one of {ORDERS}, got {order!r}.")
    mu = np.array(evals, dtype=np.float64, copy=True)
    if mu.ndim not in (1, 2) or mu.shape[-1] < 1:
        raise InputError(f"evals must be (k,) or (B, k), got shape {mu.shape}.")
    if not np.isfinite(mu).all():
        raise InputError("evals contain NaN or inf; pass a computed spectrum.")
    k = mu.shape[-1]
    for band in bands:
        band = band if isinstance(band, Band) else Band(*band)
        band.check(k)
        mu[..., band.start - 1 : band.stop] *= band.gain
    unsorted = (np.diff(mu, axis=-1) < 0).any()
    if unsorted and order == "error":
        raise InputError(
            "the edit makes the spectrum decreasing somewhere; use order='sort' to re-sort it "
            "or smaller gains."
        )
    if unsorted and order == "sort":
        mu = np.sort(mu, axis=-1)
    return mu


def decode_edit(model, evals, bands: Iterable[Band | tuple], order: str = "sort") -> dict:
    """Edit a spectrum, decode it and measure how far the decoded shape honours the edit.

    ``μ = edit_spectrum(λ, bands)``, ``X̂ = D(π(μ))`` and the model's spectrum of the result
    ``ρ(E(X̂))``; the relative error ``Σ_i |ρ_i − μ_i| / μ_i`` says how much of the edit the
    decoder could realise (an edit outside the training distribution is projected back onto
    the learnt shape space). An empty edit returns ``D(π(λ))``.

    Parameters
    ----------
    model : SpectralAutoencoder (eval mode)
    evals : (k,) float
    bands, order
        As :func:`edit_spectrum`.

    Returns
    -------
    dict with ``mu`` (k,), ``vertices`` (n, d), ``rho`` (k,) or None, ``error_rho`` (float
    or None) and ``error_unedited`` = Σ|ρ_i − λ_i|/λ_i, the distance of the result to the
    *original* spectrum (small when the edit was ignored).
    """
    from spec2shape.apps.shape_from_spectrum import decode_spectrum, encode_shape, spectral_error

    mu = edit_spectrum(evals, bands, order=order)
    vertices = decode_spectrum(model, mu)
    rho = encode_shape(model, vertices)[1] if model.rho is not None else None
    return {
        "mu": mu,
        "vertices": vertices,
        "rho": rho,
        "error_rho": None if rho is None else spectral_error(rho, mu),
        "error_unedited": None if rho is None else spectral_error(rho, evals),
    }


def refine_edit(
    model,
    evals,
    bands: Iterable[Band | tuple],
    faces,
    *,
    order: str = "sort",
    target: str = "relative",
    vertex: bool = True,
    latent_steps: int = 20,
    vertex_steps: int = 100,
    lr: float = 1e-2,
    vertex_lr: float = 1e-2,
    smoothness: float = 0.0,
    flip_barrier: float = 1.0,
    diffusion: float = 10.0,
    fem_order: int = 2,
    callback=None,
) -> dict:
    """Edit a spectrum, decode it, then refine the decode with the exact spectrum in the loop.

    Parameters
    ----------
    model : SpectralAutoencoder (eval mode), a mesh model
    evals : (k,) float
        λ of the shape to edit (the model's k).
    bands, order
        As :func:`edit_spectrum`.
    faces : (m, 3) int
        The decoder's template triangles.
    target : {"relative", "absolute"}
        What the decoded mesh's spectrum is made to match (module docstring).
    vertex : bool
        After the latent refinement, the smooth vertex-space correction.
    latent_steps, vertex_steps : int
        Adam steps of the two stages.
    lr, vertex_lr, smoothness, flip_barrier, diffusion
        :func:`refine_latent`'s ``lr``; :func:`correct_vertices`' ``lr``, ``smoothness``,
        ``diffusion`` and ``flip_barrier`` (the result never has a triangle turned by more
        than 90° from the latent decode's: the FEM spectrum cannot see a folded triangle).
    fem_order : {1, 2, 3}
        Lagrange degree of the spectrum in the loop (consistent mass). The defaults (P2,
        20 latent + 100 vertex steps, vertex lr 1e-2, diffusion τ = 10, no umbrella
        penalty) were chosen on the shipped models' test shapes
        (``benchmarks/bench_edit_refinement.py``, docs/applications.md § 4): P1 in the loop
        drifts the rest of the spectrum; without the diffused parametrisation every
        vertex step folds triangles.
    callback : callable, optional
        ``callback(done, total, misfit)`` after every misfit evaluation, ``done`` counting the
        steps of both stages (``total`` = ``latent_steps + vertex_steps``); returning
        ``False`` cancels: the best result so far is returned, with ``cancelled`` True.

    Returns
    -------
    dict with ``mu`` (k,), ``target`` (k,), ``plain`` = D(π(μ)), ``latent`` = the refined
    code's decode, ``vertices`` = the result (``latent`` when ``vertex`` is False),
    ``misfits_latent`` / ``misfits_vertex`` (per step, dimensionless), ``seconds`` and
    ``steps`` (both stages, as run) and ``seconds_latent`` (the first stage), ``cancelled``.
    """
    import torch

    from spec2shape.apps.shape_from_spectrum import decode_spectrum
    from spec2shape.baselines.latent_refinement import correct_vertices, refine_latent
    from spec2shape.spectral.autograd import fem_eigenvalues

    if target not in REFINE_TARGETS:
        raise InputError(f"target must be one of {REFINE_TARGETS}, got {target!r}.")
    lam = np.asarray(evals, dtype=np.float64)
    mu = edit_spectrum(lam, bands, order=order)
    goal = mu
    if target == "relative":
        with torch.no_grad():
            unedited = torch.as_tensor(decode_spectrum(model, lam), dtype=torch.float64)
            own = fem_eigenvalues(unedited, faces, lam.size, order=fem_order).numpy()
        goal = own * mu / lam
    total = latent_steps + (vertex_steps if vertex else 0)
    cancelled = []

    def stage(offset: int):
        if callback is None:
            return None

        def report(step: int, misfit: float):
            if callback(offset + step, total, misfit) is False:
                cancelled.append(offset + step)
                return False
            return None

        return report

    plain = decode_spectrum(model, mu)
    with torch.no_grad():  # start at π(μ), the code of D(π(μ)), whatever the target
        start = model.spectrum_to_latent(torch.as_tensor(mu[None], dtype=model.dtype))[0]
    latent = refine_latent(
        model, goal, faces, init=start.numpy(), steps=latent_steps, lr=lr, order=fem_order,
        mass="consistent", callback=stage(0),
    )  # fmt: skip
    out = {
        "mu": mu,
        "target": goal,
        "plain": plain,
        "latent": latent.vertices,
        "vertices": latent.vertices,
        "misfits_latent": latent.misfits,
        "misfits_vertex": [],
        "seconds": latent.seconds,
        "seconds_latent": latent.seconds,
        "steps": len(latent.misfits) - 1,
        "cancelled": bool(cancelled),
    }
    if vertex and not cancelled:
        corr = correct_vertices(
            latent.vertices, faces, goal, steps=vertex_steps, lr=vertex_lr,
            smoothness=smoothness, flip_barrier=flip_barrier, diffusion=diffusion,
            order=fem_order,
            mass="consistent", callback=stage(latent_steps),
        )  # fmt: skip
        out.update(
            vertices=corr.vertices,
            misfits_vertex=corr.misfits,
            seconds=latent.seconds + corr.seconds,
            steps=out["steps"] + len(corr.misfits) - 1,
            cancelled=bool(cancelled),
        )
    return out


def rest_drift(edited, unedited, bands: Iterable[Band | tuple]) -> float:
    """Mean ``|s_edited / s_unedited − 1|`` over the eigenvalues no band with a gain ≠ 1
    touches: how far an edit moved the rest of the spectrum (0: not at all); NaN when the
    bands cover all of it."""
    edited, unedited = np.asarray(edited, np.float64), np.asarray(unedited, np.float64)
    rest = np.ones(edited.shape[-1], dtype=bool)
    for band in bands:
        band = band if isinstance(band, Band) else Band(*band)
        if band.gain != 1.0:
            rest[band.start - 1 : band.stop] = False
    if not rest.any():
        return float("nan")
    return float(np.mean(np.abs(edited[rest] / unedited[rest] - 1.0)))


@dataclass(frozen=True)
class BandCheck:
    """How far one band of an edit was realised (module docstring).

    Attributes
    ----------
    band : Band
    realised : float
        Mean ratio of the edited result's spectrum to the unedited result's on the band.
    share : float
        ``(realised − 1) / (gain − 1)``, the realised fraction of the requested change.
    verdict : {"honoured", "too weak", "overshoot", "wrong direction"}
    """

    band: Band
    realised: float
    share: float
    verdict: str

    def describe(self, measured_by: str = "the FEM spectrum") -> str:
        b = self.band
        text = (
            f"λ{b.start}..λ{b.stop} × {b.gain:g}: realised × {self.realised:.3f} by "
            f"{measured_by} ({100 * self.share:.0f} % of the requested change)"
        )
        if self.verdict == "honoured":
            return text + ", honoured"
        if self.verdict == "wrong direction":
            return text + ": NOT honoured, the band moved the other way (or not at all)"
        return text + f": not honoured ({self.verdict})"


def check_edit(edited, unedited, bands: Iterable[Band | tuple]) -> list[BandCheck]:
    """Realised gain, share and verdict of every band whose gain is not 1.

    Parameters
    ----------
    edited, unedited : (k,) float
        The same kind of spectrum (FEM or ρ) of ``D(π(μ))`` and of ``D(π(λ))``.
    bands : iterable of Band or (start, stop, gain)

    Returns
    -------
    list of BandCheck
    """
    edited, unedited = np.asarray(edited, np.float64), np.asarray(unedited, np.float64)
    out = []
    for band in bands:
        band = band if isinstance(band, Band) else Band(*band)
        band.check(edited.shape[-1])
        if band.gain == 1.0:
            continue
        sel = slice(band.start - 1, band.stop)
        realised = float(np.mean(edited[sel] / unedited[sel]))
        share = (realised - 1.0) / (band.gain - 1.0)
        if share <= 0:
            verdict = "wrong direction"
        elif share < HONOURED[0]:
            verdict = "too weak"
        elif share > HONOURED[1]:
            verdict = "overshoot"
        else:
            verdict = "honoured"
        out.append(BandCheck(band, realised, float(share), verdict))
    return out
