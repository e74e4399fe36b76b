# @package _global_
# Hyper-parameter search with Optuna (hydra-optuna-sweeper, extra `launchers`), as in
# lightning-hydra-template: α (the weight of the spectral terms) and the learning rate, on a
# log scale, minimising the validation shape-from-spectrum error.
#   python src/train.py hparams_search=optuna [experiment=ict_mesh] [hydra.sweeper.n_trials=40]
# Each trial is a job of the multirun (outputs/<task_name>/multiruns/<time>/<n>);
# optimization_results.yaml in the sweep directory holds the best parameters.
defaults:
  - override /hydra/sweeper: optuna

# The metric train.py returns to the sweeper (a key of the trainer's callback metrics).
optimized_metric: val/sfs_error

hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null     # e.g. sqlite:///optuna.db to resume a study or share it between jobs
    study_name: null
    n_jobs: 1
    direction: minimize
    n_trials: 20
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 10
    params:
      model.alpha: tag(log, interval(1.0e-6, 1.0e-2))
      model.optimizer.lr: tag(log, interval(1.0e-5, 1.0e-3))
