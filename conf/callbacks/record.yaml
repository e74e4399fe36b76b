# Opt-in: append this run's record (commit, overrides, fold, seeds, epochs, wall time, every
# Table-1 number at every resolution) to a committed results CSV at the end of testing:
#   python src/train.py experiment=ict_coma_mesh 'callbacks=[default,evaluation,record]' \
#       callbacks.record.path=docs/results/ict_coma/runs.csv
# (needs the evaluation callbacks for the Table-1 numbers). A copy goes to <run dir>/record.csv.
record:
  _target_: spec2shape.evaluation.callbacks.record.RunRecord
  path: ${paths.root_dir}/docs/results/ict_coma/runs.csv
  task_name: ${task_name}
  seed: ${seed}
  data_seed: ${data.seed}
  output_dir: ${paths.output_dir}
  root_dir: ${paths.root_dir}
  overrides: null      # default: Hydra's overrides.task
