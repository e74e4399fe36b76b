# π = ridge map of t(λ) + β · MLP residual (spec2shape.models.components.ridge_map); needs a
# fixed encoder (the PCA latent). in_features / out_features are set by the model config.
_target_: spec2shape.models.components.RidgeResidualMap
in_features: ???
out_features: ???
transform: inv_sqrt   # inv_sqrt (λ^{-1/2}, a length) | log | none
hidden: [256, 256]    # residual MLP (tanh), last layer initialised at zero
residual: true        # false: the ridge map alone
group_label: identity # labels/ field grouping the rows for the weight's CV (absent: random folds)
cv_folds: 5
cv_seed: 0
remeshed_rows: false  # true: fit the ridge part on the re-meshed training shapes' spectra too
per_component: false  # true: one CV-chosen ridge weight per latent coordinate
