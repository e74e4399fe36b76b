# Single runs: outputs/<task_name>/runs/<date_time>; multiruns: one numbered directory per job.
run:
  dir: ${paths.log_dir}/${task_name}/runs/${now:%Y-%m-%d}_${now:%H-%M-%S-%f}
sweep:
  dir: ${paths.log_dir}/${task_name}/multiruns/${now:%Y-%m-%d}_${now:%H-%M-%S-%f}
  subdir: ${hydra.job.num}
job:
  chdir: false
# Refuse a run directory that cannot be created (paths.log_dir a file, read-only) and
# trainer.accelerator=gpu without a GPU before Hydra creates the run's directory: one line
# and exit status 2 (spec2shape.config.PreflightChecks).
callbacks:
  preflight_checks:
    _target_: spec2shape.config.PreflightChecks
