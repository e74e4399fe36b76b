#!/bin/bash
# The authors' schedule (2,010 epochs, epoch_1999.ckpt) in the authors' parametrisation, ρ vs
# no ρ, seed 1, side by side at nice 19. Resume: RESUME=1 ./start_pair.sh continues each run
# from its last.ckpt into a new run directory <name>_r<k>.
R=$(dirname "$0")/run_one.sh
RUNS=$(cd "$(dirname "$0")/../../../.." && pwd)/outputs/i20/runs
COMMON=(experiment=ict_coma_authors_schedule 'callbacks=[default,evaluation]' '~callbacks.spectrum_estimation_curves' logger=many_loggers callbacks.mesh_logger.every_n_epochs=100 seed=1 data.seed=1)
for rho in rho norho; do
  u=true; [ $rho = norho ] && u=false
  name=p_auth_${rho}_s1
  resume=()
  if [ -n "$RESUME" ]; then
    last=$(ls -td $RUNS/${name}* | head -1)
    k=$(ls -d $RUNS/${name}* | wc -l)
    resume=(ckpt_path=$last/checkpoints/last.ckpt); name=${name}_r$k
  fi
  nohup $R 19 $name "${COMMON[@]}" model.use_rho=$u "${resume[@]}" > /dev/null 2>&1 &
done
