# Style transfer (Eq. 8): min_v ‖W(λ_style − ρ(v))‖² + w‖v − E(X_pose)‖², then D(v).
# python src/apply.py app=style_transfer ckpt_path=... app.style=<mesh|evals|test:i> app.pose=<mesh|test:j>
# python src/apply.py app=style_transfer ckpt_path=... app.evaluate_pairs=50   # vs exact ground truth
name: style_transfer
style: test:0
pose: test:1
decimate: null        # decimate the style mesh first (its spectrum is all that is used)
w: 1.0
# Optimiser and stopping rule: Adam stops when the objective fell by less than tol
# (relative) over the last `window` steps, at `steps` at the latest (tol: null = always
# `steps`). Defaults chosen on 30 validation triples of the synthetic default run (seed 42;
# the articulated tubes, now data=synthetic_articulated, the default before issue 34):
# lr 0.01 gave the lowest error to the ground truth of lr ∈ {0.003, 0.01, 0.03, 0.1}
# (0.053 vs 0.055 / 0.073 / 0.094) and converged on 30/30 in 604 steps on average (max 3000);
# tol 1e-3 and 1e-4 gave the same error, 1e-3 in fewer steps; w: see docs/applications.md § 2.
steps: 3000
lr: 0.01
tol: 1.0e-3
window: 20
weighting: std        # std (residual / training std per eigenvalue) | none (Eq. 8 as written)
optimizer: adam       # adam | lbfgs
init: pose            # start the descent at E(X_pose) (pose, Eq. 8) | π(λ_style) (spectrum)
# The spectrum of v in Eq. 8 (issue 31): rho (ρ(v), the paper's) | fem (the exact FEM
# eigenvalues of the decoded mesh D(v), one eigensolve per step and pair; mesh models).
spectrum: rho
fem_order: 2          # Lagrange degree of spectrum=fem
# On ICT faces init=spectrum with w=0.1 was best on validation triples (4 models); it beats
# D(π(λ_style)) only for identities out of the training spread (docs/applications.md § 2).
# Evaluation against exact ground truth (datasets with generating factors: synthetic tubes,
# ICT-FaceKit's linear_model/, SMAL's smal_model/): > 0 = this many (pose, style, truth) triples.
evaluate_pairs: 0
evaluate_splits: [test]   # donor splits, e.g. [test, ood_identity] (ICT: in and out of the training spread)
evaluate_select: signal   # signal (largest min(pose, style) signal of 10x candidates) | random
evaluate_fem: true        # recompute the FEM spectra of results and truths (false: faster)
w_curve: []               # e.g. [0, 0.01, 0.1, 1, 10]: the w trade-off on the same triples (CSV + PNGs)
seed: 0
