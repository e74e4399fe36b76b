"""Laplace–Beltrami spectra: FEM matrices, eigensolver, mesh / point-cloud / planar spectra."""

from spec2shape.spectral.api import mesh_spectrum
from spec2shape.spectral.boundary import BOUNDARY_CONDITIONS
from spec2shape.spectral.eigs import smallest_eigenpairs
from spec2shape.spectral.fem import fem_matrices, lagrange_nodes
from spec2shape.spectral.planar import contour_spectrum, planar_spectrum
from spec2shape.spectral.pointcloud import point_cloud_spectrum
from spec2shape.spectral.settings import SpectrumSettings

__all__ = [
    "BOUNDARY_CONDITIONS",
    "contour_spectrum",
    "fem_matrices",
    "lagrange_nodes",
    "mesh_spectrum",
    "planar_spectrum",
    "point_cloud_spectrum",
    "smallest_eigenpairs",
    "SpectrumSettings",
]
