#!/bin/bash
# The 100-epoch COMA-like table, one run at a time at nice 10, configuration-major (so that
# the first configurations reach 3 seeds first): default ρ, default no ρ, authors' ρ,
# authors' no ρ, each seeds 1-3.
# Skips runs that already finished (resumable by re-running this script).
R=$(dirname "$0")/run_one.sh
RUNS=$(cd "$(dirname "$0")/../../../.." && pwd)/outputs/i20/runs
COMMON=(experiment=ict_coma_mesh 'callbacks=[default,evaluation]' '~callbacks.spectrum_estimation_curves' logger=many_loggers trainer.max_epochs=100)
for p in def auth; do
  extra=(); [ $p = auth ] && extra=(model=mesh_mlp_authors)
  for rho in rho norho; do
    for s in 1 2 3; do
      u=true; [ $rho = norho ] && u=false
      name=c_${p}_${rho}_s$s
      [ -f $RUNS/$name/evaluation/shape_from_spectrum.csv ] && continue
      rm -rf $RUNS/$name
      $R 10 $name "${COMMON[@]}" "${extra[@]}" model.use_rho=$u seed=$s data.seed=$s
    done
  done
done
