# One logging line per epoch with its metrics (the Hydra file log keeps it whichever progress
# bar, tqdm or rich, is shown on the terminal).
epoch_log:
  _target_: spec2shape.evaluation.callbacks.EpochLog
  every_n_epochs: 1
