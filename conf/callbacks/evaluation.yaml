# The paper's evaluation, run in trainer.test (python src/eval.py, or training with
#   python src/train.py 'callbacks=[default,evaluation]'  — then train.test=true runs it).
# Outputs land in <run dir>/evaluation/.
defaults:
  - distribution_shift
  - headline
  - _self_

shape_from_spectrum_table:
  _target_: spec2shape.evaluation.callbacks.ShapeFromSpectrumTable
  n_meshes: 3            # target/ours/NN PLY meshes per resolution column
  output_dir: ${paths.output_dir}
  # Extra Table-1 rows from other runs: {"Ours without ρ": <run dir>, ...}
  extra_results: {}
spectrum_estimation_curves:
  _target_: spec2shape.evaluation.callbacks.SpectrumEstimationCurves
  max_shapes: 20         # test shapes (each costs two point-cloud eigen-solves per test set)
  methods: [ours, nn_latent, belkin, local_triangulation]
  output_dir: ${paths.output_dir}
  seed: 0
