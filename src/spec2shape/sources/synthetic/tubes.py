"""Synthetic 3D tubes with known factors: the default ("synthetic", straight tubes whose
spectrum determines them) and the articulated family ("synthetic_articulated", bent tubes
with style and pose factors, :data:`ARTICULATED`).

Every shape is one tube of revolution-like cross-section swept along a centreline,

    X(u, φ) = c(u) + ρ(u) R(u) (e_a cos φ · x̂ + e_b sin φ · ŷ),        u ∈ [0, L], φ ∈ [0, 2π),

where ``c`` is the centreline parametrised by arc length, ``R(u)`` its rotation-minimising
frame (``R(u) ẑ = c'(u)``), ``ρ`` the radius profile and ``(e_a, e_b)`` the semi-axes of the
elliptic cross-section. Two groups of factors drive it:

* **style** (intrinsic; changes the metric and so the spectrum): length ``L``, base radius
  ``r0``, cross-section ellipticity ``e`` (``e_a = e``, ``e_b = 1/e``, so the section area is
  kept) and the radius profile ``ρ(u) = r0 (1 + Σ_m p_m cos(mπu/L) + a exp(-(u/L - t)²/2w²))``
  (a bump of relative amplitude ``a`` at the fraction ``t`` of the length, width ``w``);
* **pose** (articulation; near-isometric): the centreline is straight except at two joints
  at 1/3 and 2/3 of the length, where it bends smoothly by an angle ``θ_j`` about an axis
  at azimuth ``α_j`` in the body frame. Bending a tube of radius ``ρ`` with curvature ``κ``
  stretches its surface by a factor ``1 - κρ cos φ`` around the section: the first-order
  change averages out over ``φ`` (the area is unchanged), so eigenvalues move only at
  second order in ``κρ`` — much less than under a style change of the same magnitude.
  The default family has no pose (``max_bend = 0``).

Three isometries make style factors ambiguous from the spectrum: ``e ↔ 1/e`` (the section
turned by 90°) and the reflection ``u → L - u``, which flips the odd profile terms and
moves the bump to ``1 - t``. The default ranges keep one tube of each pair (``e ≥ 1``, a bump
always present at ``t ≤ 0.4``); the articulated family's do not (docs/datasets.md#synthetic).

The closed variant ends in rounded caps (``ρ`` multiplied by ``√(1-(1-u/h)²)`` near each
end) meeting in one pole vertex per end: a genus-0, watertight, consistently (outward)
oriented surface. The open variant drops caps and poles: a tube with two boundary loops.

Connectivity is shared by all shapes of a variant: vertex ``1 + i·n_around + j`` (closed) or
``i·n_around + j`` (open) is ring ``i``, angle ``2πj/n_around``; rings are spaced uniformly in
arc length along the style's meridian, so all poses of one style place ring ``i`` at the same
distance along the surface.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from spec2shape.errors import InputError
from spec2shape.sources.common import PrepOptions, build_or_resume, matches_existing, random_split

__all__ = [
    "ARTICULATED",
    "SYNTHETIC_OPTIONS",
    "TubeStyle",
    "TubePose",
    "SyntheticConfig",
    "tube_faces",
    "tube_vertices",
    "sample_tube_factors",
    "generate_synthetic",
    "prepare_synthetic",
]

log = logging.getLogger(__name__)
# Synthetic shapes have no physical size; they are declared metres (shapes of unit size,
# eigenvalues of order 10-10^3 like COMA's faces in metres), so the objective in metres
# weighs their terms as the paper's alpha does on COMA.
LENGTH_UNIT = "m"
# The embedded default's shared options: 30 cubic eigenvalues per shape (= model.k of the
# default run), 2 spectrum processes (the 2 cores the main job is budgeted on).
SYNTHETIC_OPTIONS = PrepOptions(K=30, order=3, workers=2, seed=0)

# Joint centres as fractions of the tube length, and the joint window width (fraction of L):
# the windows [f - w/2, f + w/2] must not overlap each other nor the end caps.
JOINT_FRACTIONS = (1.0 / 3.0, 2.0 / 3.0)
JOINT_WIDTH = 0.3
# Number of samples of the dense grids used to integrate the centreline and the meridian
# arc length before interpolating at the ring positions.
_DENSE = 4001


@dataclass(frozen=True)
class TubeStyle:
    """Intrinsic (metric-changing) parameters of one tube.

    Attributes
    ----------
    length : float
        Centreline length ``L`` (arbitrary length units).
    radius : float
        Base radius ``r0``.
    ellipticity : float
        Semi-axis ratio factor ``e``: the section is an ellipse with semi-axes
        ``r e`` and ``r / e``.
    profile : tuple of float
        Cosine coefficients ``p_1..p_M`` of the relative radius profile.
    bump_amplitude, bump_position, bump_width : float
        A Gaussian bulge (``a > 0``) or constriction (``a < 0``) of the relative radius,
        ``a exp(-(u/L - t)² / (2 w²))``, centred at the fraction ``t`` of the length with
        width ``w`` (fraction of ``L``); ``a = 0`` (the default) is no bump.
    """

    length: float
    radius: float
    ellipticity: float
    profile: tuple[float, ...]
    bump_amplitude: float = 0.0
    bump_position: float = 0.5
    bump_width: float = 0.1


@dataclass(frozen=True)
class TubePose:
    """Articulation of one tube: bend angle (radians) and bend azimuth (radians) per joint."""

    bend: tuple[float, ...]
    azimuth: tuple[float, ...]


def _check_range(name: str, rng, lo: float = -np.inf, hi: float = np.inf) -> None:
    a, b = (float(x) for x in rng)
    if not (np.isfinite(a) and np.isfinite(b) and lo <= a <= b <= hi):
        raise InputError(
            f"synthetic: {name}={tuple(rng)} must be a (low, high) pair with "
            f"{lo:g} <= low <= high <= {hi:g}."
        )


@dataclass
class SyntheticConfig:
    """Parameters of the 3D synthetic family (stored as provenance in the file).

    The defaults are the embedded default dataset (``conf/data/synthetic.yaml``): straight
    tubes whose variation is all intrinsic, so their spectrum determines them
    (docs/datasets.md#synthetic). ``conf/data/synthetic_articulated.yaml`` is the earlier
    articulated family (bent tubes, 5 poses per style, no bump) used by style transfer.

    Attributes
    ----------
    n_styles, poses_per_style : int
        The dataset holds ``n_styles * poses_per_style`` shapes: every style in several poses.
    n_rings, n_around : int
        Tube resolution: ``n_rings * n_around`` ring vertices (+2 poles when closed).
    variant : {"closed", "open"}
    length_range, radius_range, ellipticity_range : (float, float)
        Ranges of the style factors (uniform; the ellipticity log-uniform). The section with
        ellipticity ``1/e`` is the one with ``e`` turned by 90° about the axis (an isometry,
        same spectrum), so a range on one side of 1 (the default ``[1, 1.4]``) keeps the
        ellipticity identifiable; one straddling 1 (the articulated family's ``[0.8, 1.25]``)
        does not.
    profile_amplitude : float
        ``p_m ~ U(-a/m, a/m)``; with three terms ``ρ ≥ (1 - 1.83 a) r0`` (0.72 r0 at 0.15).
        Odd terms flip sign under the reflection ``u → L - u`` (an isometry), so a profile
        with odd terms is identifiable only up to that sign; the default has none (``a = 0``).
    n_profile : int
        Number of profile coefficients ``M``.
    bump_amplitude_range, bump_position_range, bump_width_range : (float, float)
        Uniform ranges of the bump's relative amplitude ``a`` (> -1), centre ``t`` and width
        ``w`` (fractions of ``L``). A centre in ``[0, 0.5]`` keeps the tube and its mirror
        image ``u → L - u`` (same spectrum) apart; ``(0, 0)`` amplitudes: no bump.
    max_bend : float
        Bend angles ``θ_j ~ U(-max_bend, max_bend)`` radians (0: straight tubes, no pose);
        with the joint window of 30 % of ``L ≥ 3.5`` and 60° the bend curvature is
        ``κ ≤ 1.0`` and ``κρ ≤ 0.64`` on the thickest tubes, so the inner side of a bend
        never folds.
    seed : int
        Seed of factors, split and point subset.
    fractions : (float, float, float)
        Train/val/test fractions.
    split_by : {"shape", "style"}
        Split shapes at random, or whole styles (test styles unseen in training).
    point_fraction : float
        Fraction of vertices in the fixed ``point_index`` subset.
    """

    n_styles: int = 1500
    poses_per_style: int = 1
    n_rings: int = 32
    n_around: int = 12
    variant: str = "closed"
    length_range: tuple[float, float] = (2.5, 7.0)
    radius_range: tuple[float, float] = (0.2, 0.45)
    ellipticity_range: tuple[float, float] = (1.0, 1.6)
    profile_amplitude: float = 0.15
    n_profile: int = 3
    bump_amplitude_range: tuple[float, float] = (0.3, 0.9)
    bump_position_range: tuple[float, float] = (0.15, 0.4)
    bump_width_range: tuple[float, float] = (0.04, 0.1)
    max_bend: float = 0.0
    seed: int = 0
    fractions: tuple[float, float, float] = (0.8, 0.1, 0.1)
    split_by: str = "shape"
    point_fraction: float = 0.2

    def __post_init__(self):
        if self.variant not in ("closed", "open"):
            raise InputError(
                f"synthetic: variant must be 'closed' or 'open', got {self.variant!r}."
            )
        if self.split_by not in ("shape", "style"):
            raise InputError(
                f"synthetic: split_by must be 'shape' or 'style', got {self.split_by!r}."
            )
        if self.n_rings < 3 or self.n_around < 3:
            raise InputError(
                f"synthetic: n_rings={self.n_rings} and n_around={self.n_around} must both be "
                ">= 3 for a valid tube mesh."
            )
        if self.n_styles < 1 or self.poses_per_style < 1:
            raise InputError(
                f"synthetic: n_styles={self.n_styles} and poses_per_style="
                f"{self.poses_per_style} must both be >= 1."
            )
        _check_range("length_range", self.length_range, lo=1e-6)
        _check_range("radius_range", self.radius_range, lo=1e-6)
        _check_range("ellipticity_range", self.ellipticity_range, lo=1e-6)
        _check_range("bump_amplitude_range", self.bump_amplitude_range, lo=-0.9)
        _check_range("bump_position_range", self.bump_position_range, lo=0.0, hi=1.0)
        _check_range("bump_width_range", self.bump_width_range, lo=1e-3)
        if not 0.0 <= self.profile_amplitude < 0.5:
            raise InputError(
                f"synthetic: profile_amplitude={self.profile_amplitude} must lie in [0, 0.5) "
                "(the radius stays positive)."
            )
        if not 0.0 <= self.max_bend <= np.pi / 2:
            raise InputError(
                f"synthetic: max_bend={self.max_bend} must lie in [0, π/2] radians (a larger "
                "bend folds the inner side of thick tubes)."
            )
        # The bend windows are 30 % of L; a bend θ over them has curvature κ = θ / (0.3 L),
        # and the inner side folds where κρ >= 1 (ρ up to r0 (1 + max bump + profile)).
        rho_max = self.radius_range[1] * (
            1.0 + max(self.bump_amplitude_range[1], 0.0) + 1.84 * self.profile_amplitude
        )
        kappa = self.max_bend / (JOINT_WIDTH * self.length_range[0])
        if kappa * rho_max >= 1.0:
            raise InputError(
                f"synthetic: max_bend={self.max_bend:.3g} rad bends the shortest tube (L = "
                f"{self.length_range[0]:g}) with curvature {kappa:.3g}, which folds its "
                f"thickest sections (radius up to {rho_max:.3g}: κρ = {kappa * rho_max:.2f} "
                ">= 1); lower max_bend or the radii, or raise the shortest length."
            )

    @property
    def n_shapes(self) -> int:
        return self.n_styles * self.poses_per_style

    @property
    def n_vertices(self) -> int:
        return self.n_rings * self.n_around + (2 if self.variant == "closed" else 0)


# The earlier articulated family (the default until issue 34): style transfer's data.
ARTICULATED = dict(
    poses_per_style=5,
    n_rings=24,
    n_around=16,
    length_range=(3.5, 5.5),
    radius_range=(0.25, 0.4),
    ellipticity_range=(0.8, 1.25),
    profile_amplitude=0.15,
    bump_amplitude_range=(0.0, 0.0),  # no bump (its centre and width then fixed, unused)
    bump_position_range=(0.5, 0.5),
    bump_width_range=(0.1, 0.1),
    max_bend=float(np.deg2rad(60.0)),
)


def tube_faces(n_rings: int, n_around: int, closed: bool) -> np.ndarray:
    """Triangles of the tube grid, oriented so that normals point outward.

    Parameters
    ----------
    n_rings, n_around : int
    closed : bool
        Add a pole vertex at each end (index 0 and the last index) closing the tube.

    Returns
    -------
    faces : ndarray, int64, shape (2 n_around (n_rings - 1) + 2 n_around · closed, 3)

    Notes
    -----
    With ``∂φ`` the direction of increasing ring angle and ``∂u`` that of increasing ring
    index, the triangle (i, j), (i, j+1), (i+1, j) has normal ``∂φ × ∂u``, which points away
    from the centreline for the right-handed section ``(cos φ, sin φ)`` around ``+ẑ``.
    """
    off = 1 if closed else 0
    i, j = np.meshgrid(np.arange(n_rings - 1), np.arange(n_around), indexing="ij")
    i, j = i.ravel(), j.ravel()
    jn = (j + 1) % n_around
    a = off + i * n_around + j
    b = off + i * n_around + jn
    c = off + (i + 1) * n_around + j
    d = off + (i + 1) * n_around + jn
    faces = [np.stack([a, b, c], 1), np.stack([b, d, c], 1)]
    if closed:
        j = np.arange(n_around)
        jn = (j + 1) % n_around
        first = off + j
        last = off + (n_rings - 1) * n_around + j
        end_pole = off + n_rings * n_around
        faces.append(np.stack([np.zeros_like(j), off + jn, first], 1))
        faces.append(
            np.stack([last, off + (n_rings - 1) * n_around + jn, np.full_like(j, end_pole)], 1)
        )
    return np.concatenate(faces).astype(np.int64)


def _axis_angle_matrices(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotation matrices about one unit ``axis`` (3,) by ``angles`` (s,) → (s, 3, 3)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s = np.sin(angles)[:, None, None]
    c = np.cos(angles)[:, None, None]
    # Rodrigues: R = I + sin t K + (1 - cos t) K².
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def _frames(s: np.ndarray, length: float, pose: TubePose) -> np.ndarray:
    """Rotation-minimising frames ``R(s)`` (len(s), 3, 3) of the articulated centreline.

    Joint ``j`` turns the frame by ``θ_j G_j(s)`` about the body-frame axis
    ``(cos α_j, sin α_j, 0)``, with ``G_j`` a linear ramp over the joint window: a circular
    arc of curvature ``κ = θ_j / (w L)``, the smallest peak curvature for a given turn (so the
    smallest metric distortion ``κρ``); the tangent stays continuous. The windows do
    not overlap, so inside a window the curve is planar and the rotation about the fixed
    (binormal) axis is exactly the rotation-minimising frame; composing body-frame rotations
    on the right turns later joints with the already bent body.
    """
    frames = np.broadcast_to(np.eye(3), (s.size, 3, 3)).copy()
    half = 0.5 * JOINT_WIDTH * length
    for f, bend, az in zip(JOINT_FRACTIONS, pose.bend, pose.azimuth, strict=True):
        centre = f * length
        g = np.clip((s - (centre - half)) / (2.0 * half), 0.0, 1.0)
        axis = np.array([np.cos(az), np.sin(az), 0.0])
        frames = frames @ _axis_angle_matrices(axis, bend * g)
    return frames


def _radius_profile(u: np.ndarray, style: TubeStyle, closed: bool) -> np.ndarray:
    """Mean section radius ``ρ(u)`` (same units as ``u``), with round caps when closed."""
    length = style.length
    rho = np.ones_like(u)
    for m, p in enumerate(style.profile, start=1):
        rho += p * np.cos(m * np.pi * u / length)
    if style.bump_amplitude != 0.0:
        z = (u / length - style.bump_position) / style.bump_width
        rho += style.bump_amplitude * np.exp(-0.5 * z**2)
    rho *= style.radius
    if closed:
        # Cap height h = r0: near each end ρ follows a quarter ellipse, which reaches the
        # axis with a vertical tangent (a smooth pole) and joins the tube with slope 0.
        h = style.radius
        d = np.minimum(u, length - u)
        near = d < h
        rho[near] *= np.sqrt(1.0 - (1.0 - d[near] / h) ** 2)
    return rho


def _ring_positions(style: TubeStyle, n_rings: int, closed: bool) -> np.ndarray:
    """Axial positions of the rings, equally spaced in meridian arc length.

    Returns ``u`` of shape (n_rings + 2,) including the poles (closed) or (n_rings,) (open).
    """
    u = np.linspace(0.0, style.length, _DENSE)
    rho = _radius_profile(u, style, closed)
    seg = np.hypot(np.diff(u), np.diff(rho))
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    n_pts = n_rings + 2 if closed else n_rings
    targets = np.linspace(0.0, arc[-1], n_pts)
    return np.interp(targets, arc, u)


def tube_vertices(style: TubeStyle, pose: TubePose, n_rings: int, n_around: int, closed: bool):
    """Vertex positions of one tube, in the connectivity of :func:`tube_faces`.

    Parameters
    ----------
    style : TubeStyle
    pose : TubePose
    n_rings, n_around : int
    closed : bool

    Returns
    -------
    vertices : ndarray, float64, shape (n_rings * n_around + 2 * closed, 3)
        Centred at the centroid of the vertices; the unbent tube runs along +z.
    """
    u = _ring_positions(style, n_rings, closed)
    # Integrate the centreline c(u) = ∫ R(t) ẑ dt on a dense grid (trapezoid rule), then
    # interpolate it at the ring positions.
    dense = np.linspace(0.0, style.length, _DENSE)
    tangent = _frames(dense, style.length, pose)[:, :, 2]
    steps = 0.5 * (tangent[1:] + tangent[:-1]) * np.diff(dense)[:, None]
    line = np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    centre = np.stack([np.interp(u, dense, line[:, a]) for a in range(3)], axis=1)
    frames = _frames(u, style.length, pose)
    rho = _radius_profile(u, style, closed)
    phi = 2.0 * np.pi * np.arange(n_around) / n_around
    section = np.stack(
        [style.ellipticity * np.cos(phi), np.sin(phi) / style.ellipticity, np.zeros_like(phi)],
        axis=1,
    )  # (n_around, 3), in the body frame
    rings = centre[:, None, :] + rho[:, None, None] * np.einsum("rij,aj->rai", frames, section)
    if closed:
        # Rings 1..n_rings of u are the ring vertices; u[0] and u[-1] are the poles.
        pts = np.concatenate([centre[:1], rings[1:-1].reshape(-1, 3), centre[-1:]])
    else:
        pts = rings.reshape(-1, 3)
    return pts - pts.mean(axis=0)


def sample_tube_factors(cfg: SyntheticConfig) -> tuple[list[TubeStyle], list[TubePose]]:
    """Draw ``n_styles`` styles and, per style, ``poses_per_style`` poses (deterministic).

    The first pose of every style is the straight tube (all bends 0), a reference "rest
    pose"; the others are random. Styles and poses come from independent streams of
    ``numpy.random.default_rng(cfg.seed)`` spawned children, so changing ``poses_per_style``
    does not change the styles.

    Returns
    -------
    styles : list of TubeStyle, length n_styles
    poses : list of TubePose, length n_styles * poses_per_style (style-major order)
    """
    # spawn(3)[:2] are spawn(2)'s children: the bump stream (the third) was added without
    # changing the styles and poses that a seed drew before it.
    style_rng, pose_rng, bump_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence(cfg.seed).spawn(3)
    )
    styles = []
    m = np.arange(1, cfg.n_profile + 1)
    for _ in range(cfg.n_styles):
        length = style_rng.uniform(*cfg.length_range)
        radius = style_rng.uniform(*cfg.radius_range)
        ell = float(np.exp(style_rng.uniform(*np.log(cfg.ellipticity_range))))
        prof = style_rng.uniform(-1.0, 1.0, cfg.n_profile) * cfg.profile_amplitude / m
        bump = (
            bump_rng.uniform(*cfg.bump_amplitude_range),
            bump_rng.uniform(*cfg.bump_position_range),
            bump_rng.uniform(*cfg.bump_width_range),
        )
        styles.append(
            TubeStyle(
                float(length),
                float(radius),
                ell,
                tuple(float(p) for p in prof),
                *(float(b) for b in bump),
            )
        )
    poses = []
    n_joints = len(JOINT_FRACTIONS)
    for _ in range(cfg.n_styles):
        for p in range(cfg.poses_per_style):
            bend = pose_rng.uniform(-cfg.max_bend, cfg.max_bend, n_joints)
            az = pose_rng.uniform(0.0, 2.0 * np.pi, n_joints)
            if p == 0:
                bend = np.zeros(n_joints)
            poses.append(TubePose(tuple(float(b) for b in bend), tuple(float(a) for a in az)))
    return styles, poses


def _factor_table(styles: list[TubeStyle], poses: list[TubePose], n_shapes: int, per: int):
    """Per-shape factor arrays (name -> (n_shapes,) float64) and labels (style, pose ids)."""
    style_id = np.arange(n_shapes) // per
    factors = {
        "style_length": np.array([styles[s].length for s in style_id]),
        "style_radius": np.array([styles[s].radius for s in style_id]),
        "style_ellipticity": np.array([styles[s].ellipticity for s in style_id]),
    }
    for m in range(len(styles[0].profile)):
        factors[f"style_profile_{m + 1}"] = np.array([styles[s].profile[m] for s in style_id])
    for name in ("amplitude", "position", "width"):
        factors[f"style_bump_{name}"] = np.array(
            [getattr(styles[s], f"bump_{name}") for s in style_id]
        )
    for j in range(len(JOINT_FRACTIONS)):
        factors[f"pose_bend_{j + 1}"] = np.array([poses[i].bend[j] for i in range(n_shapes)])
        factors[f"pose_azimuth_{j + 1}"] = np.array([poses[i].azimuth[j] for i in range(n_shapes)])
    labels = {"style": style_id.astype(np.int64), "pose": np.arange(n_shapes) % per}
    return factors, labels


def generate_synthetic(cfg: SyntheticConfig, n_shapes: int | None = None, progress: bool = False):
    """Generate the 3D synthetic family in memory (deterministic from ``cfg.seed``).

    Parameters
    ----------
    cfg : SyntheticConfig
    n_shapes : int, optional
        Keep only the first ``n_shapes`` of the ``n_styles * poses_per_style`` shapes
        (style-major order); default all.
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    dict with
        ``vertices`` (N, n, 3) float64; ``faces`` (m, 3) int64; ``split`` (N,) str;
        ``factors`` name -> (N,) float64; ``labels`` {"style", "pose"} -> (N,) int64;
        ``point_index`` (p,) int64 (fixed vertex subset, ``cfg.point_fraction`` of n).
    """
    from tqdm.auto import tqdm

    from spec2shape.geometry.sampling import vertex_subset

    n_total = cfg.n_shapes if n_shapes is None else int(n_shapes)
    if not 1 <= n_total <= cfg.n_shapes:
        raise InputError(
            f"synthetic: n_shapes={n_shapes} must lie in [1, n_styles * poses_per_style = "
            f"{cfg.n_shapes}]."
        )
    closed = cfg.variant == "closed"
    styles, poses = sample_tube_factors(cfg)
    faces = tube_faces(cfg.n_rings, cfg.n_around, closed)
    per = cfg.poses_per_style
    vertices = np.empty((n_total, cfg.n_vertices, 3))
    for i in tqdm(range(n_total), desc="synthetic shapes", disable=not progress):
        vertices[i] = tube_vertices(styles[i // per], poses[i], cfg.n_rings, cfg.n_around, closed)
    factors, labels = _factor_table(styles, poses, n_total, per)
    groups = labels["style"] if cfg.split_by == "style" else None
    split = random_split(n_total, cfg.fractions, seed=cfg.seed, groups=groups)
    point_index = np.asarray(
        vertex_subset(cfg.n_vertices, fraction=cfg.point_fraction, seed=cfg.seed), dtype=np.int64
    )
    return {
        "vertices": vertices,
        "faces": faces,
        "split": split,
        "factors": factors,
        "labels": labels,
        "point_index": point_index,
    }


def _pair(value) -> tuple[float, float]:
    """A (low, high) range from a tuple, list or Hydra ListConfig."""
    pair = tuple(float(v) for v in value)
    if len(pair) != 2:
        raise InputError(f"synthetic: a range must be a (low, high) pair, got {value!r}.")
    return pair


def prepare_synthetic(
    path: str | Path,
    n_shapes: int = 1500,
    poses_per_style: int = 1,
    n_rings: int = 32,
    n_around: int = 12,
    variant: str = "closed",
    split_by: str = "shape",
    length_range: tuple[float, float] = (2.5, 7.0),
    radius_range: tuple[float, float] = (0.2, 0.45),
    ellipticity_range: tuple[float, float] = (1.0, 1.6),
    profile_amplitude: float = 0.15,
    bump_amplitude_range: tuple[float, float] = (0.3, 0.9),
    bump_position_range: tuple[float, float] = (0.15, 0.4),
    bump_width_range: tuple[float, float] = (0.04, 0.1),
    max_bend: float = 0.0,
    options: PrepOptions = SYNTHETIC_OPTIONS,
) -> Path:
    """Generate the 3D synthetic dataset file and compute its spectra (resumable).

    Parameters
    ----------
    path : path-like
        Output ``.h5`` file.
    n_shapes : int
        Number of shapes; ``ceil(n_shapes / poses_per_style)`` styles are drawn.
    poses_per_style : int
        Poses per style (pose 0 is the straight rest pose; with ``max_bend = 0`` all are).
    n_rings, n_around : int
        Tube resolution (``n_rings * n_around`` vertices, +2 poles when closed).
    variant : {"closed", "open"}
        Capped watertight tubes or open tubes with two boundary loops.
    split_by : {"shape", "style"}
        Random 80/10/10 split of shapes, or of whole styles (test styles unseen in training).
    length_range, radius_range, ellipticity_range, profile_amplitude, bump_amplitude_range, \
bump_position_range, bump_width_range, max_bend
        The factor ranges of :class:`SyntheticConfig` (the defaults: the embedded default
        dataset; :data:`ARTICULATED` holds the articulated family's).
    options : PrepOptions
        K, FEM order, workers, seed (of factors, split and point subset), overwrite
        (regenerate even if ``path`` exists), spectra, progress; default
        :data:`SYNTHETIC_OPTIONS` (K = 30, cubic, 2 workers).

    Returns
    -------
    Path
        The dataset file, with all spectra computed.

    Notes
    -----
    Re-running with the same arguments reuses the existing file and only computes the spectra
    still missing (``evals_done``); shapes are a deterministic function of the arguments.
    """
    from spec2shape.data.store import write_dataset

    path = Path(path)
    K, seed = options.require_K("prepare_synthetic"), options.seed
    n_styles = -(-int(n_shapes) // int(poses_per_style))
    cfg = SyntheticConfig(
        n_styles=n_styles,
        poses_per_style=poses_per_style,
        n_rings=n_rings,
        n_around=n_around,
        variant=variant,
        length_range=_pair(length_range),
        radius_range=_pair(radius_range),
        ellipticity_range=_pair(ellipticity_range),
        profile_amplitude=float(profile_amplitude),
        bump_amplitude_range=_pair(bump_amplitude_range),
        bump_position_range=_pair(bump_position_range),
        bump_width_range=_pair(bump_width_range),
        max_bend=float(max_bend),
        seed=seed,
        split_by=split_by,
    )
    params = {**asdict(cfg), "n_shapes": int(n_shapes), "K": int(K)}
    generator = "spec2shape.sources.synthetic.prepare_synthetic"

    def build() -> None:
        data = generate_synthetic(cfg, n_shapes=n_shapes, progress=options.progress)
        write_dataset(
            path,
            vertices=data["vertices"],
            faces=data["faces"],
            K=K,
            split=data["split"],
            labels=data["labels"],
            factors=data["factors"],
            points=data["vertices"][:, data["point_index"]],
            point_index=data["point_index"],
            attrs={
                "source": (
                    f"synthetic {'articulated' if cfg.max_bend > 0 else 'straight'} tubes "
                    f"({variant})"
                ),
                "generator": generator,
                "length_unit": LENGTH_UNIT,
                "parameters": params,
                "seed": int(seed),
            },
            overwrite=True,
        )

    def same(p: Path) -> bool:
        return matches_existing(p, generator, params)

    return build_or_resume(path, build, options, reuse=same)
