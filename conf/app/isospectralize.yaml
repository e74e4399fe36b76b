# Isospectralization (Cosmo et al. 2019), no trained model: deform app.source until its first
# app.k eigenvalues match app.target's (a mesh, or an eigenvalue file .npy/.txt of λ1..λk).
# Planar meshes (2D, or z = 0) are optimised in the plane with app.boundary; surfaces in R³
# with the surface method (Neumann). docs/baselines/isospectralization.md
# python src/apply.py app=isospectralize app.source=start.obj app.target=drum.obj
name: isospectralize
source: null
target: null
k: 20
boundary: null         # null: follows the mesh (planar: dirichlet; surface: neumann) | dirichlet | neumann
config: {}             # overrides of (Planar)IsospectralizationConfig, e.g. {steps: 300}
