# Spectrum of a point cloud: ρ(E(X)) (PointNet checkpoint) beside Belkin and local triangulation.
# python src/apply.py app=point_spectrum ckpt_path=<pointnet run>.ckpt app.input=cloud.ply
name: point_spectrum
input: test:0
reference: null       # optional true spectrum (eigenvalue file or mesh); test:<i> has one
methods: [belkin, local_triangulation]
