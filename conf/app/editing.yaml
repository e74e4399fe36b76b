# Spectrum editing: μ = band gains × λ, decode D(π(μ)), compare ρ(E(D(π(μ)))) with μ.
# python src/apply.py app=editing ckpt_path=... app.input=test:0 app.preset=low_pass
name: editing
input: test:0
decimate: null
preset: low_pass      # low_pass (first n eigenvalues × gain) | band_pass (last n) | null (use bands)
n: 12
gain: null            # null: the preset's default (low_pass 0.8, band_pass 1.2)
bands: []             # with preset=null: [[start, stop, gain], ...], 1-based inclusive indices
order: sort           # sort | keep | error (edits that break monotonicity)
sweep_gains: [0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4]   # realised vs requested gain plot
evaluate_shapes: 0    # > 0: the edit on this many test shapes, realised / requested per band by FEM
# The exact spectrum in the loop (issue 31): refine D(π(μ)) so that its own FEM spectrum
# matches the edit on all k eigenvalues — the band and the unedited rest (apps/editing.py).
refine: false
refine_target: relative   # relative: the unedited decode's spectrum × μ/λ | absolute: μ itself
refine_vertices: true     # after the latent refinement, a smooth vertex-space correction
refine_latent_steps: 20
refine_vertex_steps: 100
refine_vertex_lr: 0.01    # Adam step of the vertex correction / bounding-box diagonal
refine_smoothness: 0.0    # weight of its umbrella (smoothness) penalty
refine_diffusion: 10.0    # τ of dX = (I + τL)⁻¹U, the smooth ("large steps") parametrisation
refine_flip_barrier: 1.0  # barrier on triangle normals turning > 60° (none is ever > 90°)
refine_order: 2           # Lagrange degree of the spectrum in the loop (1 | 2 | 3); the check
                          # uses the dataset's own (cubic). Defaults chosen by
                          # benchmarks/bench_edit_refinement.py (docs/applications.md § 4).
