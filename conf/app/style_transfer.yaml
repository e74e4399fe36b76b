# Style transfer (Eq. 8): min_v ‖W(λ_style − ρ(v))‖² + w‖v − E(X_pose)‖², then D(v).
# python src/apply.py app=style_transfer ckpt_path=... app.style=<mesh|evals|test:i> app.pose=<mesh|test:j>
name: style_transfer
style: test:0
pose: test:1
decimate: null        # decimate the style mesh first (its spectrum is all that is used)
w: 1.0
steps: 300
lr: 0.01
weighting: std        # std (residual / training std per eigenvalue) | none (Eq. 8 as written)
optimizer: adam       # adam | lbfgs
evaluate_pairs: 0     # > 0: quantitative synthetic evaluation over this many test pairs
seed: 0
