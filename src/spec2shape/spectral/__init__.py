"""Laplace–Beltrami spectra: FEM matrices, eigensolver, mesh / point-cloud / planar spectra."""

from .api import mesh_spectrum
from .boundary import BOUNDARY_CONDITIONS
from .eigs import smallest_eigenpairs
from .fem import fem_matrices, lagrange_nodes
from .planar import contour_spectrum, planar_spectrum
from .pointcloud import point_cloud_spectrum

__all__ = [
    "BOUNDARY_CONDITIONS",
    "contour_spectrum",
    "fem_matrices",
    "lagrange_nodes",
    "mesh_spectrum",
    "planar_spectrum",
    "point_cloud_spectrum",
    "smallest_eigenpairs",
]
