# The baselines D(π(λ)) has to beat (training mean shape, NN by spectrum, ridge λ → X) as
# TensorBoard scalars val/baseline/* beside val/sfs_error (same metric, val split, fitted once
# per fit), test/baseline/* and a rendered figure of test shapes (ground truth / ours / NN).
headline_baselines:
  _target_: spec2shape.evaluation.callbacks.HeadlineBaselines
  n_shapes: 3            # test shapes in the figure (0: none)
