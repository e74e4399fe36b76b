#!/bin/bash
# The in-distribution split (docs/results/ict/, data/ict_face.h5 prepared with the command
# there) re-run with the committed code, for issue 20's comparison with ridge regression and
# latent_fit.py: experiment=ict_mesh at 100 epochs, α = 1e-4, ρ then no ρ, seeds 1-3, one
# run at a time (the 2,010-epoch pair holds the other cores). Finished runs (with
# evaluation/shape_from_spectrum.csv) are skipped, so re-running resumes the queue.
R=$(dirname "$0")/run_one.sh
RUNS=$(cd "$(dirname "$0")/../../../.." && pwd)/outputs/i20/runs
for rho in rho norho; do
  u=true; [ $rho = norho ] && u=false
  for s in 1 2 3; do
    name=o_def_${rho}_s$s
    [ -f "$RUNS/$name/evaluation/shape_from_spectrum.csv" ] && continue
    rm -rf "${RUNS:?}/$name"
    $R "${NICE:-0}" "$name" experiment=ict_mesh trainer.max_epochs=100 \
      'callbacks=[default,evaluation]' '~callbacks.spectrum_estimation_curves' \
      logger=many_loggers model.use_rho=$u seed=$s data.seed=$s
  done
done
