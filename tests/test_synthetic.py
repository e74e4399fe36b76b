"""Synthetic datasets: topology, correspondence, factors, spectra, determinism, configs."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh
from scipy.special import jnp_zeros

from spec2shape.data.store import open_dataset
from spec2shape.errors import InputError
from spec2shape.geometry.checks import check_manifold, connected_components
from spec2shape.sources.common import PrepOptions
from spec2shape.sources.synthetic import (
    SyntheticConfig,
    generate_synthetic,
    polygon_area,
    prepare_synthetic,
    prepare_synthetic2d,
    random_split,
    sample_tube_factors,
    star_contour,
    tube_faces,
    tube_vertices,
)
from spec2shape.sources.synthetic.tubes import ARTICULATED, SYNTHETIC_OPTIONS, TubePose, TubeStyle

REPO = Path(__file__).resolve().parents[1]
STRAIGHT = TubePose((0.0, 0.0), (0.0, 0.0))
# prepare_synthetic's keyword arguments of the articulated family (ARTICULATED's ranges).
ARTICULATED_KW = {k: v for k, v in ARTICULATED.items() if k != "poses_per_style"}


def _euler(vertices, faces) -> int:
    edges = np.unique(
        np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1),
        axis=0,
    )
    return len(vertices) - len(edges) + len(faces)


@pytest.fixture(scope="module")
def small_file(tmp_path_factory) -> Path:
    """4 styles x 3 poses at the default resolution, K = 20 (the spectra also feed the
    pose-versus-style test)."""
    path = tmp_path_factory.mktemp("synthetic") / "synthetic.h5"
    return prepare_synthetic(path, **SMALL)


# The small articulated file: 4 styles x 3 poses at the articulated family's resolution.
OPTIONS_2D = PrepOptions(K=8, workers=1, progress=False)
SMALL = dict(
    ARTICULATED_KW,
    n_shapes=12,
    poses_per_style=3,
    options=PrepOptions(K=20, workers=1, progress=False),
)


@pytest.mark.parametrize("family", ["default", "articulated"])
def test_closed_tubes_are_watertight_outward_genus0(family):
    extra = ARTICULATED if family == "articulated" else {}
    cfg = SyntheticConfig(**{**extra, "n_styles": 3, "poses_per_style": 3})
    data = generate_synthetic(cfg)
    faces = data["faces"]
    assert data["vertices"].shape == (9, cfg.n_vertices, 3)
    for v in data["vertices"]:
        mesh = trimesh.Trimesh(v, faces, process=False)
        assert mesh.is_watertight and mesh.is_winding_consistent
        assert mesh.volume > 0  # consistent *outward* orientation
        assert connected_components(faces, len(v))[0] == 1
        assert _euler(v, faces) == 2  # a sphere
    check_manifold(faces)


def test_open_tubes_have_two_boundary_loops():
    cfg = SyntheticConfig(n_styles=2, poses_per_style=2, variant="open")
    data = generate_synthetic(cfg)
    faces = data["faces"]
    assert data["vertices"].shape[1] == cfg.n_rings * cfg.n_around
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert (counts == 1).sum() == 2 * cfg.n_around  # the first and the last ring
    for v in data["vertices"]:
        mesh = trimesh.Trimesh(v, faces, process=False)
        assert not mesh.is_watertight and mesh.is_winding_consistent
        assert _euler(v, faces) == 0  # an annulus
        assert connected_components(faces, len(v))[0] == 1


def test_straight_tube_matches_the_surface_of_revolution():
    # Pose 0 is straight: ring i lies in the plane z = const at radius rho(u_i) (ellipse with
    # semi-axes rho e, rho / e) around the z axis.
    cfg = SyntheticConfig(n_styles=1, poses_per_style=1)
    (style,), (pose,) = sample_tube_factors(cfg)
    assert pose.bend == (0.0, 0.0)
    v = tube_vertices(style, pose, cfg.n_rings, cfg.n_around, closed=True)
    rings = v[1:-1].reshape(cfg.n_rings, cfg.n_around, 3)
    assert np.ptp(rings[..., 2], axis=1).max() < 1e-12
    centre = rings.mean(axis=1)
    np.testing.assert_allclose(
        centre[:, :2], np.broadcast_to(v[0, :2], (cfg.n_rings, 2)), atol=1e-12
    )
    e = style.ellipticity
    x, y = (rings[..., 0] - centre[:, None, 0]) / e, (rings[..., 1] - centre[:, None, 1]) * e
    r = np.hypot(x, y)
    assert np.ptp(r, axis=1).max() < 1e-12
    # The tube has the style's length between its poles.
    assert np.linalg.norm(v[-1] - v[0]) == pytest.approx(style.length, rel=1e-12)


def test_straight_tube_radius_is_the_closed_form_profile_with_its_bump():
    # Ring i at height u_i above the first pole has (ellipse-normalised) radius
    # r0 (1 + Σ p_m cos(mπu/L) + a exp(-(u/L - t)² / 2w²)) times the quarter-ellipse cap
    # factor near the ends, written out here independently of the generator; rings are
    # equally spaced along the meridian (the polyline through (u_i, ρ_i)) up to the
    # chord-vs-arc error.
    cfg = SyntheticConfig(n_styles=3, poses_per_style=1)
    styles, _ = sample_tube_factors(cfg)
    for style in styles:
        assert style.bump_amplitude != 0.0
        v = tube_vertices(style, STRAIGHT, cfg.n_rings, cfg.n_around, closed=True)
        rings = v[1:-1].reshape(cfg.n_rings, cfg.n_around, 3)
        u = rings[:, 0, 2] - v[0, 2]
        x = (rings[..., 0] - v[0, 0]) / style.ellipticity
        y = (rings[..., 1] - v[0, 1]) * style.ellipticity
        r = np.hypot(x, y).mean(axis=1)
        big_l, r0 = style.length, style.radius
        t, w, a = style.bump_position, style.bump_width, style.bump_amplitude
        prof = sum(p * np.cos(m * np.pi * u / big_l) for m, p in enumerate(style.profile, 1))
        expect = r0 * (1 + prof + a * np.exp(-0.5 * ((u / big_l - t) / w) ** 2))
        d = np.minimum(u, big_l - u)
        expect = np.where(d < r0, expect * np.sqrt(np.clip(1 - (1 - d / r0) ** 2, 0, 1)), expect)
        np.testing.assert_allclose(r, expect, rtol=1e-9, atol=1e-12)
        meridian = np.concatenate([[0.0], r, [0.0]]), np.concatenate([[0.0], u, [big_l]])
        steps = np.hypot(np.diff(meridian[0]), np.diff(meridian[1]))
        assert np.ptp(steps) < 0.05 * steps.mean()


def test_open_cylinder_has_the_flat_cylinder_area_and_spectrum():
    # No bump, no profile, circular section, open: the mesh is an n-gonal prism, a flat
    # surface of length L and circumference C = 2 n r sin(π/n); its area is C L and its
    # Neumann spectrum (mπ/L)² + (2πj/C)² (j > 0 twice), exactly, up to the FEM error.
    from spec2shape.spectral import mesh_spectrum

    big_l, r, n_rings, n_around = 3.0, 0.3, 25, 16
    style = TubeStyle(big_l, r, 1.0, (), 0.0)
    v = tube_vertices(style, STRAIGHT, n_rings, n_around, closed=False)
    faces = tube_faces(n_rings, n_around, closed=False)
    c = 2 * n_around * r * np.sin(np.pi / n_around)
    assert trimesh.Trimesh(v, faces, process=False).area == pytest.approx(c * big_l, rel=1e-12)
    exact = sorted(
        (m * np.pi / big_l) ** 2 + (2 * np.pi * j / c) ** 2
        for m in range(12)
        for j in range(3)
        for _ in range(2 if j else 1)
    )[1:13]
    np.testing.assert_allclose(mesh_spectrum(v, faces, k=12, order=3), exact, rtol=2e-3)


def test_the_isometries_keep_the_spectrum_and_the_default_family_excludes_them():
    # Three isometries of a straight tube: the section e ↔ 1/e (a 90° turn about the axis),
    # the odd profile terms' sign flip and the bump's mirror t ↔ 1 - t (both the reflection
    # u ↔ L - u). Each keeps the spectrum (to round-off: the meshes are congruent) but moves
    # the vertices; the default ranges (e ≥ 1, t ≤ 1/2, no profile) keep one of each pair.
    from spec2shape.spectral import mesh_spectrum

    faces = tube_faces(24, 12, closed=True)
    base = TubeStyle(4.0, 0.3, 1.2, (0.1, -0.05, 0.04), 0.5, 0.3, 0.08)
    twins = [
        TubeStyle(4.0, 0.3, 1 / 1.2, (0.1, -0.05, 0.04), 0.5, 0.3, 0.08),
        TubeStyle(4.0, 0.3, 1.2, (-0.1, -0.05, -0.04), 0.5, 0.7, 0.08),
    ]
    other = TubeStyle(4.0, 0.3, 1.2, (0.1, 0.05, 0.04), 0.5, 0.3, 0.08)  # even term flipped

    def shape(s):
        return tube_vertices(s, STRAIGHT, 24, 12, closed=True)

    ref = mesh_spectrum(shape(base), faces, k=20, order=3)
    for twin in twins:
        np.testing.assert_allclose(mesh_spectrum(shape(twin), faces, k=20, order=3), ref, rtol=1e-8)
        assert np.abs(shape(twin) - shape(base)).max() > 0.05
    assert np.abs(mesh_spectrum(shape(other), faces, k=20, order=3) / ref - 1).max() > 1e-2
    cfg = SyntheticConfig()
    assert cfg.ellipticity_range[0] >= 1.0 and cfg.bump_position_range[1] <= 0.5
    assert cfg.max_bend == 0.0 and cfg.poses_per_style == 1
    # Odd profile terms are oriented only by a bump that is always there and off-centre.
    if cfg.profile_amplitude > 0:
        assert np.prod(cfg.bump_amplitude_range) > 0 and cfg.bump_position_range[1] < 0.5


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"ellipticity_range": (1.4, 1.0)}, "ellipticity_range"),
        ({"bump_position_range": (0.2, 1.5)}, "bump_position_range"),
        ({"bump_amplitude_range": (-1.0, 0.5)}, "bump_amplitude_range"),
        ({"length_range": (0.0, 3.0)}, "length_range"),
        ({"max_bend": 2.0}, "max_bend"),
        (  # 69° on short, thick, bumped tubes: κρ = 1.6 x 0.72 > 1
            {"max_bend": 1.2, "length_range": (2.5, 7), "bump_amplitude_range": (0, 0.8)},
            "folds",
        ),
        ({"profile_amplitude": 0.6}, "profile_amplitude"),
    ],
)
def test_bad_factor_ranges_are_refused_with_the_parameter_named(bad, match):
    with pytest.raises(InputError, match=match):
        SyntheticConfig(**bad)


def test_data_configs_match_the_generator_defaults():
    # conf/data/synthetic.yaml spells out prepare_synthetic's defaults, and
    # synthetic_articulated.yaml the ARTICULATED family's ranges (the CLI uses the same).
    import inspect

    from omegaconf import OmegaConf

    defaults = {
        k: p.default
        for k, p in inspect.signature(prepare_synthetic).parameters.items()
        if p.default is not inspect.Parameter.empty
    }
    cfg = SyntheticConfig()
    for name in (
        "poses_per_style",
        "n_rings",
        "n_around",
        "length_range",
        "radius_range",
        "ellipticity_range",
        "profile_amplitude",
        "bump_amplitude_range",
        "bump_position_range",
        "bump_width_range",
        "max_bend",
    ):
        assert defaults[name] == getattr(cfg, name), name
    default = OmegaConf.to_container(OmegaConf.load(REPO / "conf/data/synthetic.yaml").prepare)
    for key, value in default.items():
        if not key.startswith("_") and key != "options":
            want = defaults[key]
            assert (tuple(value) if isinstance(value, list) else value) == want, key
    # ... and its options block the generator's default PrepOptions, field by field.
    options = {k: v for k, v in default["options"].items() if not k.startswith("_")}
    assert PrepOptions(**options) == SYNTHETIC_OPTIONS == defaults["options"]
    art = OmegaConf.to_container(
        OmegaConf.load(REPO / "conf/data/synthetic_articulated.yaml").prepare
    )
    for key, value in ARTICULATED.items():
        assert (tuple(value) if isinstance(value, list) else value) == pytest.approx(art[key]), key


def test_pose_preserves_area_and_lengths_style_changes_them():
    # Bending a tube about an arc keeps its area exactly (Pappus: the 1 - κρcosφ stretch
    # averages out), so poses are near-isometric; styles change the area by O(10 %).
    cfg = SyntheticConfig(**{**ARTICULATED, "n_styles": 4, "poses_per_style": 4})
    data = generate_synthetic(cfg)
    area = np.array([trimesh.Trimesh(v, data["faces"]).area for v in data["vertices"]])
    area = area.reshape(4, 4)
    assert np.abs(area / area[:, :1] - 1).max() < 2e-3
    assert np.abs(area[:, 0] / area[0, 0] - 1)[1:].min() > 2e-2
    # ... while the embedding changes a lot: vertices move by a sizeable fraction of L.
    disp = np.linalg.norm(data["vertices"][1] - data["vertices"][0], axis=1).max()
    assert disp > 0.1 * data["factors"]["style_length"][0]


def test_file_correspondence_factors_split_points(small_file):
    with open_dataset(small_file) as ds:
        assert ds.shared_faces and ds.n_shapes == 12 and ds.K == 20 and ds.dim == 3
        verts = ds.load_vertices()
        assert verts.shape == (12, 24 * 16 + 2, 3)
        np.testing.assert_array_equal(ds.faces(), tube_faces(24, 16, closed=True))
        factors, labels = ds.factors, ds.labels
        for name in (
            "style_length",
            "style_radius",
            "style_ellipticity",
            "style_profile_1",
            "pose_bend_1",
            "pose_bend_2",
            "pose_azimuth_1",
            "pose_azimuth_2",
        ):
            assert factors[name].shape == (12,)
        np.testing.assert_array_equal(labels["style"], np.repeat(np.arange(4), 3))
        # Style factors are constant within a style, poses vary.
        assert np.ptp(factors["style_length"].reshape(4, 3), axis=1).max() == 0
        assert np.ptp(factors["pose_bend_1"].reshape(4, 3), axis=1).min() > 0
        # The stored length is the centreline length of the rest pose: pole-to-pole distance.
        rest = verts[labels["pose"] == 0]
        np.testing.assert_allclose(
            np.linalg.norm(rest[:, -1] - rest[:, 0], axis=1),
            factors["style_length"][labels["pose"] == 0],
            rtol=1e-5,
        )
        idx = ds.point_index
        assert idx.shape == (77,) and len(np.unique(idx)) == 77  # 20 % of 386
        np.testing.assert_array_equal(ds.points, verts[:, idx])
        sizes = [len(ds.split_indices(s)) for s in ("train", "val", "test")]
        assert sum(sizes) == 12 and sizes[0] >= 9
        ev = ds.evals
    assert np.isfinite(ev).all() and (ev > 0).all() and (np.diff(ev, axis=1) >= 0).all()


def test_pose_changes_the_spectrum_much_less_than_style(small_file):
    with open_dataset(small_file) as ds:
        ev = ds.evals.reshape(4, 3, -1)

    def rel(a, b):
        return np.linalg.norm(a - b) / np.linalg.norm(b)

    pose = [rel(ev[s, p], ev[s, 0]) for s in range(4) for p in (1, 2)]
    style = [rel(ev[s, 0], ev[t, 0]) for s in range(4) for t in range(s + 1, 4)]
    # Measured at the default resolution (24 styles x 4 poses, K = 60): pose median 1.3 %,
    # style median 14 %; require a factor >= 4 between the medians.
    assert np.median(pose) < 0.04
    assert np.median(style) > 4 * np.median(pose)


def test_generation_is_deterministic_and_seeded():
    cfg = SyntheticConfig(n_styles=3, poses_per_style=2)
    a, b = generate_synthetic(cfg), generate_synthetic(cfg)
    np.testing.assert_array_equal(a["vertices"], b["vertices"])
    np.testing.assert_array_equal(a["split"], b["split"])
    np.testing.assert_array_equal(a["point_index"], b["point_index"])
    c = generate_synthetic(SyntheticConfig(n_styles=3, poses_per_style=2, seed=1))
    assert np.abs(c["vertices"] - a["vertices"]).max() > 1e-2


def test_rerun_resumes_and_refuses_other_parameters(small_file, tmp_path):
    with open_dataset(small_file) as ds:
        before = ds.evals.copy()
    with h5py.File(small_file, "r+") as f:  # simulate a run killed before rows 3 and 7
        f["evals"][[3, 7]] = np.full((2, 20), np.nan)
        f["evals_done"][[3, 7]] = False
    prepare_synthetic(small_file, **SMALL)
    with open_dataset(small_file) as ds:
        np.testing.assert_allclose(ds.evals, before, rtol=1e-10)
    with pytest.raises(ValueError, match="different parameters"):
        prepare_synthetic(small_file, **{**SMALL, "poses_per_style": 4})
    with pytest.raises(ValueError, match="different parameters"):
        prepare_synthetic(small_file, **{**SMALL, "bump_amplitude_range": (0.0, 0.1)})


def test_split_by_group_keeps_groups_together():
    groups = np.repeat(np.arange(50), 4)
    split = random_split(200, (0.8, 0.1, 0.1), seed=3, groups=groups)
    for g in range(50):
        assert len(set(split[groups == g])) == 1
    counts = {s: len(set(groups[split == s])) for s in ("train", "val", "test")}
    assert counts == {"train": 40, "val": 5, "test": 5}


def test_disk_contour_has_the_neumann_disk_spectrum():
    # a = b = 0 gives a circle of radius s; Neumann eigenvalues of the disk are (j'_{n,m}/s)²
    # (multiplicity 2 for n > 0). The 128-gon differs from the disk by O((2π/128)²).
    from spec2shape.spectral import planar_spectrum

    s = 1.2
    boundary = star_contour(np.zeros(3), np.zeros(3), s, 128)
    assert polygon_area(boundary) == pytest.approx(np.pi * s**2, rel=1e-3)
    # jnp_zeros(0, m) are the non-zero roots of J0' (the root 0 is the dropped constant mode).
    roots = sorted((z, n) for n in range(6) for z in jnp_zeros(n, 3))
    exact = np.array([z**2 / s**2 for z, n in roots for _ in range(2 if n else 1)])[:10]
    ev = planar_spectrum(boundary, k=10, order=3, max_area=polygon_area(boundary) / 400)
    np.testing.assert_allclose(ev, exact, rtol=3e-3)


def test_synthetic2d_file(tmp_path):
    path = prepare_synthetic2d(tmp_path / "s2d.h5", n_shapes=6, options=OPTIONS_2D)
    with open_dataset(path) as ds:
        assert ds.dim == 2 and ds.shared_faces and ds.faces().shape == (0, 3)
        assert ds.attrs["geometry"] == "planar_contour"
        v = ds.load_vertices()
        ev = ds.evals.copy()
        factors = ds.factors
    assert v.shape == (6, 128, 2)
    # Boundary vertex j of every shape lies at angle 2πj/128 (correspondence by angle).
    theta = np.mod(np.arctan2(v[..., 1], v[..., 0]), 2 * np.pi)
    np.testing.assert_allclose(
        theta, np.broadcast_to(2 * np.pi * np.arange(128) / 128, theta.shape), atol=1e-5
    )
    radius = np.hypot(v[..., 0], v[..., 1])
    assert (radius > 0.3 * factors["style_scale"][:, None]).all()
    assert (ev > 0).all() and (np.diff(ev, axis=1) >= 0).all()
    # Szegő–Weinberger: among planar domains of given area the disk maximises the first
    # non-zero Neumann eigenvalue, λ1·area ≤ j'_{1,1}² π ≈ 10.65; non-circular domains lie
    # strictly below it.
    area = np.array([polygon_area(c.astype(float)) for c in v])
    bound = jnp_zeros(1, 1)[0] ** 2 * np.pi
    assert (ev[:, 0] * area < bound).all() and (ev[:, 0] * area > 0.5 * bound).all()
    with h5py.File(path, "r+") as f:
        f["evals"][[1, 4]] = np.full((2, 8), np.nan)
        f["evals_done"][[1, 4]] = False
    prepare_synthetic2d(path, n_shapes=6, options=OPTIONS_2D)
    with open_dataset(path) as ds:
        np.testing.assert_allclose(ds.evals, ev, rtol=1e-10)


@pytest.mark.parametrize("name", ["synthetic", "synthetic_articulated", "synthetic2d", "ict_face"])
def test_data_configs_compose(name, tmp_path):
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose(config_name="train", overrides=[f"data={name}", f"paths.data_dir={tmp_path}"])
    assert cfg.data.path == f"{tmp_path}/{name}.h5"
    assert cfg.data.batch_size == 16
    assert cfg.data.k == cfg.model.k
    if name == "ict_face":
        assert cfg.data.prepare is None
        assert "data_prep/ict_facekit.py" in cfg.data.prepare_hint
        dm = instantiate(cfg.data)
        with pytest.raises(FileNotFoundError, match="ict_facekit.py"):
            dm.prepare_data()
        return
    # The embedded datasets generate themselves on first use: a tiny one here.
    small = {"n_shapes": 4, "options": {"K": 8, "workers": 1, "progress": False}}
    if name.startswith("synthetic") and name != "synthetic2d":
        small.update(poses_per_style=2, n_rings=10, n_around=8)
    else:
        small.update(n_boundary=32)
    dm = instantiate(cfg.data, prepare=small, k=8)
    dm.prepare_data()
    dm.setup()
    batch = next(iter(dm.train_dataloader()))
    d = 2 if name == "synthetic2d" else 3
    assert batch["vertices"].shape[1:] == (dm.n_vertices, d)
    assert batch["evals"].shape[1] == 8


def test_files_written_under_the_old_generator_name_are_reused(tmp_path):
    import numpy as np

    from spec2shape.data.store import write_dataset
    from spec2shape.sources.synthetic import matches_existing

    path = tmp_path / "old.h5"
    tri = np.array([[0, 1, 2]])
    write_dataset(
        path,
        vertices=np.eye(3, dtype=np.float32)[None],
        faces=tri,
        split=["train"],
        K=1,
        attrs={
            "generator": "spec2shape.datasets.synthetic.prepare_synthetic",
            "parameters": {"a": 1},
        },
    )
    assert matches_existing(path, "spec2shape.sources.synthetic.prepare_synthetic", {"a": 1})
    with pytest.raises(ValueError, match="different parameters"):
        matches_existing(path, "spec2shape.sources.synthetic.prepare_synthetic", {"a": 2})


def test_the_stored_factors_regenerate_every_shape_of_both_families(tmp_path):
    # apps.ground_truth rebuilds a tube from factors/style_* (bump included) and pose_*:
    # FactorModel.check refuses a row its own factors do not regenerate.
    from dataclasses import asdict

    from spec2shape.apps.ground_truth import TUBES_GENERATOR, factor_model
    from spec2shape.data.store import write_dataset
    from spec2shape.runs.inputs import RunData

    for name, extra in (("default", {}), ("articulated", ARTICULATED)):
        cfg = SyntheticConfig(**{**extra, "n_styles": 3, "poses_per_style": 2})
        data = generate_synthetic(cfg)
        n = len(data["vertices"])
        path = write_dataset(
            tmp_path / f"{name}.h5",
            vertices=data["vertices"],
            faces=data["faces"],
            K=2,
            split=["train"] * n,
            labels=data["labels"],
            factors=data["factors"],
            evals=np.tile([1.0, 2.0], (n, 1)),
            attrs={"generator": TUBES_GENERATOR, "parameters": {**asdict(cfg), "K": 2}},
        )
        model = factor_model(RunData.open(path, 2))
        for row in range(n):
            model.check(row)
        assert (data["factors"]["style_bump_amplitude"] != 0).all() == (name == "default")


def test_the_articulated_family_reproduces_the_earlier_default():
    # Vertices and split of the generator as of commit cf1b31b (the articulated default
    # before issue 34), SyntheticConfig(n_styles=2, poses_per_style=5), rows 1 and 7,
    # vertices 0, 100, 385: the bump stream was added without moving the old streams.
    data = generate_synthetic(SyntheticConfig(**{**ARTICULATED, "n_styles": 2}))
    old = [
        [
            [0.4382688478524379, -0.7687416613503025, -2.362042859152752],
            [0.5375990302730707, -0.5011556886650244, -0.9410494501822528],
            [-1.1586605217496593, 1.4830895140417364, 1.6518329783225023],
        ],
        [
            [-0.07218002153309797, 0.024577079159962635, -1.7932050001444537],
            [0.07007051926450056, 0.43217245737719184, -0.8926717363625],
            [-0.04283280333079596, -0.10811699986312492, 1.7911116721407376],
        ],
    ]
    np.testing.assert_allclose(data["vertices"][[1, 7]][:, [0, 100, 385]], old, rtol=1e-10)
    assert data["split"].tolist() == ["train", "test"] + ["train"] * 6 + ["val", "train"]
