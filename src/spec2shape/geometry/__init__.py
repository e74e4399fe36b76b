"""Meshes, point clouds and distances."""

from spec2shape.geometry.checks import (
    check_manifold,
    connected_components,
    largest_component,
    validate_mesh,
)
from spec2shape.geometry.io import (
    CleanReport,
    clean_mesh,
    load_mesh,
    load_obj_raw,
    load_points,
    save_mesh,
)
from spec2shape.geometry.remesh import (
    apply_barycentric,
    barycentric_coordinates,
    barycentric_transfer,
    decimate,
)
from spec2shape.geometry.sampling import sample_surface, sample_surface_nonuniform, vertex_subset

__all__ = ["check_manifold", "connected_components", "largest_component", "validate_mesh"]
__all__ += ["CleanReport", "clean_mesh", "load_mesh", "load_obj_raw", "load_points", "save_mesh"]
__all__ += ["apply_barycentric", "barycentric_coordinates", "barycentric_transfer", "decimate"]
__all__ += ["sample_surface", "sample_surface_nonuniform", "vertex_subset"]
__all__ += ["chamfer_distance", "nearest_neighbors"]


def __getattr__(name):
    # The torch-based distances are imported on first use, so that numpy-only users (data
    # preparation workers) do not pay torch's import time.
    if name in ("chamfer_distance", "nearest_neighbors"):
        from spec2shape.geometry import chamfer

        return getattr(chamfer, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
