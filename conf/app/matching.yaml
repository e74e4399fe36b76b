# Matching from spectrum: decode both spectra, sparse pairs through the template, dense by
# functional maps + ZoomOut (meshes) or nearest neighbours (point clouds); ICP baseline.
# python src/apply.py app=matching ckpt_path=... app.a=a.obj app.b=b.obj
name: matching
a: test:0
b: test:1
labels: null          # optional (n_A,) .npy per-vertex labels of A, transferred to B
k0: 20                # initial functional-map size (fitted to the sparse pairs)
k1: 60                # ZoomOut final size
icp_iterations: 100
# ICT evaluation (Kim et al. 2011 curve): app.evaluate_ict=<ICT-FaceKit FaceXModel dir>
evaluate_ict: null
n_pairs: 20
identity_scale: 1.5   # identity weights ~ N(0, s²); training uses 1.0
seed: 2020
# The same on remeshed pairs of the run's own test shapes (any dataset, e.g. synthetic):
evaluate_dataset: false
