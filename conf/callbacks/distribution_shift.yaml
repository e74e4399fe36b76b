# Shape from spectrum in and out of the training distribution (spec2shape.evaluation.shift):
# D(π(λ)), D(E(X)), NN and the mean shape on the test split and every ood_* split of the
# file (data_prep/ict_facekit.py --ood-identities / --ood-expression-identities).
# Writes <run dir>/evaluation/distribution_shift.{csv,md,json}. Mesh mode only.
distribution_shift:
  _target_: spec2shape.evaluation.shift.DistributionShiftTable
  splits: null           # null = test + every ood_* split present
  output_dir: ${paths.output_dir}
