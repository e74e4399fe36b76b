"""The explorer's state without a GUI: an input shape, an edit of its spectrum, D(π(μ)).

One *update* of the explorer is

    μ      = edit(λ)                  band gains (``apps.editing``) and per-eigenvalue gains
    z      = π(μ)                     or, interpolating towards a second shape B at t ∈ [0, 1],
             π((1−t) μ + t λ_B)       in eigenvalue space, or (1−t) π(μ) + t π(λ_B) in latent space
    X̂      = D(z)                     the decoded shape (template vertices or a point cloud)
    ρ(X̂)   = ρ(E(X̂))                  the spectrum the model reads back from X̂ (models with ρ)
    d_i    = ‖X̂_i − X_i‖              displacement from the input X, per vertex

The displacement is per vertex only when the input is in the decoder's vertex correspondence
(a shape of the run's dataset in mesh mode, or a loaded mesh with the template's vertices
and faces); otherwise (point clouds, other meshes) it is the distance from each decoded
vertex to the nearest input vertex.

Inputs: the run's dataset split (``Run.datamodule``, the run opened by
:func:`spec2shape.runs.run.open_run` as apply and eval open it) or a file, read by the one
input loader of the applications (:func:`spec2shape.runs.inputs.load_spectrum`: same file
types, same component policy, same messages as ``src/apply.py``). A loaded mesh gets its
spectrum exactly as the dataset's were computed (``Run.settings``, the
:class:`~spec2shape.spectral.settings.SpectrumSettings` recorded in the dataset file); a loaded
point cloud gets ρ(E(P)) from a point-cloud model (the paper's spectrum from a point cloud)
or the Belkin et al. point-cloud Laplacian for a mesh model; an eigenvalue file has no
shape of its own, so its input shape is D(π(λ)) (displacements then show what the edit
changes). Units must match the training data (a mesh in millimetres for a model trained in
centimetres gives eigenvalues 100× too small); a spectrum far outside the training range is
warned about (:func:`~spec2shape.runs.inputs.range_warning`, as in ``src/apply.py``).

"Make it exact" (:meth:`ExplorerSession.make_exact`, mesh models) replaces the one forward
pass by the refinement with the exact spectrum in the loop
(:func:`~spec2shape.apps.editing.refine_edit`): the decoded mesh's own FEM spectrum is made
to match the edit, and the result is checked by the dataset's FEM settings — the check of
``src/apply.py app=editing`` — against the unedited decode D(π(λ)).

Everything here is plain numpy/torch so it is tested and benchmarked without a browser;
:mod:`spec2shape.explorer.app` puts it on a page.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from spec2shape.apps.editing import (
    Band,
    BandCheck,
    band_pass,
    check_edit,
    edit_spectrum,
    low_pass,
    refine_edit,
)
from spec2shape.data.batch import batch_shapes
from spec2shape.errors import InputError
from spec2shape.geometry.io import save_mesh
from spec2shape.runs.inputs import load_spectrum
from spec2shape.spectral.settings import SpectrumSettings

log = logging.getLogger(__name__)

__all__ = ["Decoded", "Edit", "ExactEdit", "ExplorerSession", "Shape"]

SPACES = ("latent", "eigenvalue")


@dataclass(frozen=True)
class Shape:
    """An input of the explorer.

    Attributes
    ----------
    name : str
    vertices : (n, d) float64
        Vertices, or points when ``faces`` is None.
    faces : (m, 3) int64 or None
    evals : (k,) float64
        Its spectrum λ1..λk.
    in_template : bool
        Vertices correspond one-to-one to the decoder's output vertices.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray | None
    evals: np.ndarray
    in_template: bool = False


@dataclass
class Edit:
    """The edit of the input's spectrum and the interpolation towards a second shape.

    ``low_pass`` and ``band_pass`` are the gains of the paper's two named edits (λ1..λ12,
    λ(k−11)..λk, Fig. 8); ``band`` a free band (start, stop, gain) over 1-based indices;
    ``gains`` one gain per eigenvalue (all applied in this order, so they multiply).
    """

    k: int
    low_pass: float = 1.0
    band_pass: float = 1.0
    band: tuple[int, int, float] = (1, 1, 1.0)
    gains: np.ndarray = field(default=None)  # type: ignore[assignment]
    other: str | None = None
    t: float = 0.0
    space: str = "latent"

    def __post_init__(self) -> None:
        if self.gains is None:
            self.gains = np.ones(self.k)
        if self.band == (1, 1, 1.0):
            self.band = (1, self.k, 1.0)

    def bands(self) -> list[Band]:
        """The edit as bands for :func:`~spec2shape.apps.editing.edit_spectrum`."""
        out = [low_pass(self.k, gain=self.low_pass), band_pass(self.k, gain=self.band_pass)]
        out.append(Band(*self.band))
        out += [Band(i + 1, i + 1, float(g)) for i, g in enumerate(self.gains) if g != 1.0]
        return out


@dataclass(frozen=True)
class Decoded:
    """One update: the edited spectrum, the latent code and the decoded shape.

    Attributes
    ----------
    mu : (k,) float64
        The spectrum that was decoded (the edit, interpolated towards ``Edit.other``).
    latent : (latent_dim,) float32
    vertices : (n, d) float32
        D(z).
    faces : (m, 3) int64 or None
        The template's faces (mesh models), None for point clouds.
    rho : (k,) float64 or None
        ρ(E(D(z))), None for models without ρ.
    displacement : (n,) float64
        Distance of each decoded vertex from the input (module docstring).
    """

    mu: np.ndarray
    latent: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray | None
    rho: np.ndarray | None
    displacement: np.ndarray


@dataclass(frozen=True)
class ExactEdit:
    """The result of :meth:`ExplorerSession.make_exact`.

    Attributes
    ----------
    decoded : Decoded
        The refined mesh (``mu`` = the edit; ``latent`` = E and ``rho`` = ρ(E(·)) of the
        refined mesh, which the vertex correction may have moved off the decoder's manifold).
    fem : (k,) float64
        Its spectrum by the dataset's FEM settings (what was realised).
    fem_unedited : (k,) float64
        The same spectrum of the unedited decode D(π(λ)), the baseline of the checks.
    checks : list of BandCheck
        Per band with gain ≠ 1, by the FEM spectrum.
    steps : int
        Refinement steps run (fewer than asked when cancelled).
    seconds : float
    cancelled : bool
    """

    decoded: Decoded
    fem: np.ndarray
    fem_unedited: np.ndarray
    checks: list
    steps: int
    seconds: float
    cancelled: bool


class ExplorerSession:
    """Spectrum exploration over a trained model (see the module docstring).

    Parameters
    ----------
    model : SpectralAutoencoder
        In eval mode.
    shapes : sequence of Shape
        The selectable inputs (e.g. the run's test split); the first is the initial input.
    faces : (m, 3) int array or None
        The decoder's template faces (mesh models), None for point-cloud models.
    order : {"sort", "keep", "error"}
        What ``edit_spectrum`` does with an edit that breaks the ordering of μ.
    settings : SpectrumSettings
        How the dataset's spectra were computed (used for loaded meshes); default the
        project's.
    train_evals : (N, k) float, optional
        The training spectra, for the out-of-range warning of loaded files.
    source : str
        The dataset's ``generator`` attribute (the page adds notes for some datasets).
    """

    def __init__(
        self,
        model,
        shapes,
        faces: np.ndarray | None,
        *,
        order: str = "sort",
        settings: SpectrumSettings | None = None,
        train_evals: np.ndarray | None = None,
        source: str = "",
    ):
        self.model = model
        self.k = int(model.hparams.k)  # the run's k (Run.k is model.hparams.k)
        self.faces = None if faces is None else np.asarray(faces, dtype=np.int64)
        self.shapes = {s.name: s for s in shapes}
        if not self.shapes:
            raise InputError("the explorer needs at least one input shape.")
        for s in self.shapes.values():
            self._check_spectrum(s)
        self.order = order
        self.settings = SpectrumSettings() if settings is None else settings
        self.train_evals = train_evals
        self.source = source
        self.current = next(iter(self.shapes.values()))
        self.edit = Edit(self.k)

    @classmethod
    def from_run(cls, run, split: str = "test", max_shapes: int = 100, **kwargs):
        """The explorer over ``split`` of a trained run's dataset (an ``open_run`` result,
        whose overrides say where the data is); ``kwargs`` go to the constructor
        (``order``).

        Raises
        ------
        FileNotFoundError, ValueError
            From the datamodule: a missing dataset file (with the command that creates it),
            a malformed one, or a missing split.
        """
        dm = run.datamodule(split)
        rows = dm.split_indices(split)[:max_shapes]
        loaders = {"train": dm.train_dataloader, "val": dm.val_dataloader}
        dataset = loaders.get(split, dm.test_dataloader)().dataset
        shapes = []
        for i in range(len(rows)):
            item = dataset[i]
            x, kind = batch_shapes(item)
            shapes.append(
                Shape(
                    f"{split} {int(item['index'])}",
                    x.double().numpy(),
                    dm.faces if kind == "mesh" else None,
                    item["evals"].double().numpy(),
                    in_template=kind == "mesh",
                )
            )
        return cls(
            run.model,
            shapes,
            dm.faces if run.mode == "mesh" else None,
            settings=run.settings,
            train_evals=dm.train_evals(),
            source=run.generator,
            **kwargs,
        )

    # -- inputs ------------------------------------------------------------------------------
    def _check_spectrum(self, shape: Shape) -> None:
        if shape.evals.shape != (self.k,):
            raise InputError(
                f"{shape.name}: spectrum has shape {shape.evals.shape}, the model maps k={self.k} "
                "eigenvalues; use a dataset / file prepared with at least k eigenvalues."
            )

    def select(self, name: str) -> Shape:
        """Make the input named ``name`` (one of :attr:`shapes`) the current one."""
        if name not in self.shapes:
            raise KeyError(f"no input shape {name!r}; choose one of {sorted(self.shapes)[:5]}…")
        self.current = self.shapes[name]
        return self.current

    def add_shape(self, shape: Shape, select: bool = True) -> Shape:
        """Add an input (an action's result, a loaded file) and optionally select it."""
        self._check_spectrum(shape)
        self.shapes[shape.name] = shape
        if select:
            self.current = shape
        return shape

    def load_file(self, path: str | os.PathLike, name: str | None = None) -> Shape:
        """Load a mesh, point-cloud or eigenvalue file and select it.

        Read by :func:`spec2shape.runs.inputs.load_spectrum` (module docstring), with the
        dataset's FEM settings and the out-of-training-range warning.

        Raises
        ------
        MissingFileError, InputError
            The loader's, naming the file and the fix.
        """
        s = load_spectrum(
            path,
            self.k,
            settings=self.settings,
            model=self.model,
            train_evals=self.train_evals,
        )
        vertices, faces, in_template = s.vertices, s.faces, False
        if vertices is None:  # an eigenvalue file: its shape is D(π(λ))
            with torch.no_grad():
                z = self.model.spectrum_to_latent(torch.as_tensor(s.evals[None]).float())
                vertices = self.model.decode(z)[0].double().numpy()
            faces, in_template = self.faces, True
        elif (
            self.faces is not None
            and faces is not None
            and vertices.shape[0] == self.model.hparams.n_vertices
            and np.array_equal(faces, self.faces)
        ):
            in_template = True
        shape = Shape(
            name or s.name,
            np.asarray(vertices, np.float64),
            faces,
            np.asarray(s.evals, np.float64),
            in_template=in_template,
        )
        return self.add_shape(shape)

    # -- updates -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Undo every edit and the interpolation (the input stays)."""
        self.edit = Edit(self.k)

    def spectrum(self) -> np.ndarray:
        """μ = the edit of the current input's λ, (k,) float64."""
        return edit_spectrum(self.current.evals, self.edit.bands(), order=self.order)

    def decode(self) -> Decoded:
        """Run one update (module docstring) for the current input and edit."""
        edit = self.edit
        if edit.space not in SPACES:
            raise InputError(f"interpolation space must be one of {SPACES}, got {edit.space!r}.")
        mu = self.spectrum()
        other = self.shapes.get(edit.other) if edit.other else None
        t = float(np.clip(edit.t, 0.0, 1.0)) if other is not None else 0.0
        if t and edit.space == "eigenvalue":
            mu = (1 - t) * mu + t * other.evals
        model = self.model
        with torch.no_grad():
            batch = torch.as_tensor(np.stack([mu, other.evals]) if t else mu[None]).float()
            z = model.spectrum_to_latent(batch)
            z = (1 - t) * z[:1] + t * z[1:] if t and edit.space == "latent" else z[:1]
            x = model.decode(z)
            rho = model.spectrum_from_shape(x)[0].double().numpy() if model.rho else None
        vertices = x[0].numpy()
        return Decoded(
            mu=mu,
            latent=z[0].numpy(),
            vertices=vertices,
            faces=self.faces,
            rho=rho,
            displacement=self.displacement(vertices),
        )

    def edit_checks(self, decoded: Decoded) -> list[BandCheck]:
        """Per band of the current edit (gain ≠ 1), how far the decoded shape follows it:
        ρ(E(D(π(μ)))) against ρ of the unedited decode D(π(λ))
        (:func:`~spec2shape.apps.editing.check_edit`; ρ, not the FEM, because it must keep up
        with a slider). Empty without ρ or while interpolating towards another shape."""
        if decoded.rho is None or (self.edit.other and self.edit.t > 0):
            return []
        with torch.no_grad():
            lam = torch.as_tensor(self.current.evals[None]).float()
            base = self.model.spectrum_from_shape(self.model.shape_from_spectrum(lam))
        return check_edit(decoded.rho, base[0].double().numpy(), self.edit.bands())

    def make_exact(self, callback=None, **options) -> ExactEdit:
        """Refine the current edit with the exact spectrum in the loop (module docstring).

        Parameters
        ----------
        callback : callable, optional
            ``callback(done, total, misfit)`` after every step; ``False`` cancels (the best
            result so far is returned, ``cancelled`` True).
        **options
            Keywords of :func:`~spec2shape.apps.editing.refine_edit` (``fem_order``,
            ``latent_steps``, ``vertex_steps``, ``target``, ``vertex``, …).

        Raises
        ------
        InputError
            A point-cloud model, an interpolation in progress, or no band with a gain ≠ 1.
        """
        if self.faces is None:
            raise InputError(
                "make it exact needs a mesh model: the FEM spectrum of the decoded mesh is in "
                "the loop, and a point-cloud decoder has no mesh."
            )
        if self.edit.other and self.edit.t > 0:
            raise InputError(
                "make it exact refines an edit of the input's spectrum; set the interpolation's "
                "t to 0 first."
            )
        bands = [b for b in self.edit.bands() if b.gain != 1.0]
        if not bands:
            raise InputError("make it exact: there is no edit yet; move a gain slider first.")
        lam = self.current.evals
        out = refine_edit(
            self.model, lam, bands, self.faces, order=self.order, callback=callback, **options
        )
        vertices = np.asarray(out["vertices"], dtype=np.float64)
        with torch.no_grad():
            x = torch.as_tensor(vertices[None]).float()
            z = self.model.encode(x)[0].numpy()
            rho = self.model.spectrum_from_shape(x)[0].double().numpy() if self.model.rho else None
            base = self.model.shape_from_spectrum(torch.as_tensor(lam[None]).float())[0]
        name = self.current.name
        fem = self.settings.spectrum(vertices, self.faces, self.k, source=f"exact edit of {name}")
        fem_base = self.settings.spectrum(
            base.double().numpy(), self.faces, self.k, source=f"D(π(λ)) of {name}"
        )
        decoded = Decoded(
            mu=out["mu"],
            latent=z,
            vertices=vertices.astype(np.float32),
            faces=self.faces,
            rho=rho,
            displacement=self.displacement(vertices),
        )
        return ExactEdit(
            decoded=decoded,
            fem=fem,
            fem_unedited=fem_base,
            checks=check_edit(fem, fem_base, bands),
            steps=int(out["steps"]),
            seconds=float(out["seconds"]),
            cancelled=bool(out["cancelled"]),
        )

    def displacement(self, vertices: np.ndarray) -> np.ndarray:
        """(n,) distance of each decoded vertex from the current input (module docstring)."""
        ref = self.current.vertices
        if self.current.in_template and ref.shape == vertices.shape:
            return np.linalg.norm(vertices - ref, axis=1)
        return cKDTree(ref).query(vertices)[0]

    def save(self, decoded: Decoded, directory: str | os.PathLike, stem: str) -> list[Path]:
        """Write the decoded shape (``<stem>.ply``: mesh, or vertices only for point clouds)
        and the decoded spectrum μ (``<stem>_mu.npy``, (k,) float64) into ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        ply, npy = directory / f"{stem}.ply", directory / f"{stem}_mu.npy"
        vertices = as_3d(decoded.vertices)
        if decoded.faces is not None:
            save_mesh(ply, vertices, decoded.faces)
        else:
            import trimesh

            trimesh.PointCloud(vertices).export(ply)
        np.save(npy, decoded.mu)
        log.info("saved %s and %s", ply, npy)
        return [ply, npy]


def as_3d(vertices: np.ndarray) -> np.ndarray:
    """(n, 2) planar shapes padded with z = 0, (n, 3) unchanged (float64)."""
    v = np.asarray(vertices, dtype=np.float64)
    return np.pad(v, ((0, 0), (0, 3 - v.shape[1]))) if v.shape[1] < 3 else v
