"""A toy SMAL model written as the real pickles are (chumpy objects, without chumpy)."""

import pickle
import sys
import types

import numpy as np
import scipy.sparse as sp
import trimesh


class FakeChumpy:
    """Registers a module ``chumpy.ch`` with a class ``Ch`` that pickles like chumpy's (its
    state is ``__dict__`` minus the unpicklable caches, the value under ``x``) while the
    fixture is written, and removes it afterwards."""

    def __enter__(self):
        mod, ch = types.ModuleType("chumpy"), types.ModuleType("chumpy.ch")

        class Ch:
            def __init__(self, x):
                self.x = np.asarray(x, dtype=np.float64)
                self._dirty_vars = set()
                self._parents, self._cache = {}, {"r": None}

            def __getstate__(self):
                d = dict(self.__dict__)
                del d["_parents"], d["_cache"]
                return d

            def __setstate__(self, d):
                self.__dict__.update(d)

        class Select(Ch):  # a derived chumpy op: no stored value
            def __init__(self, a):
                self.a = a
                self._parents, self._cache = {}, {}

        for cls in (Ch, Select):
            cls.__module__, cls.__qualname__ = "chumpy.ch", cls.__name__
        ch.Ch, ch.Select, mod.ch = Ch, Select, ch
        sys.modules["chumpy"], sys.modules["chumpy.ch"] = mod, ch
        return ch

    def __exit__(self, *exc):
        del sys.modules["chumpy"], sys.modules["chumpy.ch"]


def toy_model_arrays(seed=0):
    """A 3-joint chain (root -> 1 -> 2) on a 42-vertex sphere, one-hot weights by x."""
    rng = np.random.default_rng(seed)
    sphere = trimesh.creation.icosphere(subdivisions=1)
    v = np.asarray(sphere.vertices) * [2.0, 1.0, 1.0]
    part = np.digitize(v[:, 0], [-0.7, 0.7])  # 0: x<-0.7, 1: middle, 2: x>0.7
    weights = np.eye(3)[part]
    reg = np.zeros((3, len(v)))
    for j in range(3):
        reg[j, part == j] = 1.0 / (part == j).sum()  # joint = centroid of its part
    return {
        "v_template": v,
        "f": np.asarray(sphere.faces, dtype=np.uint32),
        "shapedirs": rng.normal(0, 0.02, (len(v), 3, 4)),
        "posedirs": rng.normal(0, 0.01, (len(v), 3, 18)),
        "J_regressor": sp.csc_matrix(reg),
        "weights": weights,
        "kintree_table": np.array([[2**32 - 1, 0, 1], [0, 1, 2]], dtype=np.uint32),
        "bs_type": "lrotmin",
    }, part


def write_model(path, arrays):
    with FakeChumpy() as ch:
        payload = {
            k: ch.Ch(a) if k in ("v_template", "shapedirs", "posedirs", "weights") else a
            for k, a in arrays.items()
        }
        path.write_bytes(pickle.dumps(payload, protocol=2))


def write_families(path, n_betas=4, n_families=2):
    rng = np.random.default_rng(7)
    means = rng.normal(0, 1, (n_families, n_betas))
    A = rng.normal(0, 0.3, (n_families, n_betas, n_betas))
    covs = A @ A.transpose(0, 2, 1) + 0.05 * np.eye(n_betas)
    path.write_bytes(
        pickle.dumps(
            {
                "cluster_means": list(means),
                "cluster_cov": list(covs),
                "toys_betas": rng.normal(size=(3, n_betas)),
            },
            protocol=2,
        )
    )
    return means, covs
