#!/bin/bash
# queue_folds.sh: the leave-one-subject-out table (issue 29): folds 0-5 of data=ict_coma_folds
# × {default ρ, default no ρ, authors' (fixed preset) ρ, authors' no ρ}, 100 epochs, one seed
# per fold (seed 1), fold-major (every configuration of fold 0 first), one run at a time.
# Each run appends its record to docs/results/ict_coma/runs.csv (callbacks=record).
# Resumable: a run whose directory holds record.csv is done and skipped; any other run
# directory (an interrupted run) is removed and the run restarted. Re-run this script to resume.
# Refuses to start while the fold file's spectra are incomplete (its preparation resumes with
# the same data_prep command; the check reads the file without an HDF5 lock, so it never
# blocks the preparation writing it).
#   NICE (default 19), PYTHON (default .venv/bin/python), SPEC2SHAPE_DATA_DIR (default data/),
#   FOLDS (default "0 1 2 3 4 5"), CONFIGS (default "def_rho def_norho auth_rho auth_norho"),
#   WAIT (seconds to wait for the file to become complete, polling every 5 min; default 0),
#   CONFIGS may also name the recommended model (issue 32) and its ablations: rec
#   (model=recommended), rec_lin (π's ridge map alone: model.pi.residual=false), rec_none (no
#   input transform: model.pi.transform=none), rec_rand (the ridge weight's CV over random
#   folds, not identities: model.pi.group_label=null), rec_rm (the ridge part also
#   fitted on the re-meshed training shapes' spectra: model.pi.remeshed_rows=true), rec_pc (one
#   ridge weight per latent coordinate: model.pi.per_component=true), rec_log (log λ as π's
#   input: model.pi.transform=log); SEEDS (default "1") the seeds per run.
#   ALPHA (model.alpha for every run of the queue, e.g. 1.6e-6 for the α sweep; default unset:
#   the experiment's balance value 1.6e-5; the run name gets the suffix _a$ALPHA).
#   setsid nohup docs/results/ict_coma/scripts/queue_folds.sh > outputs/i29/logs/queue.log 2>&1 &
cd "$(dirname "$0")/../../../.." || exit 1
ROOT=$PWD
PY=${PYTHON:-.venv/bin/python}
export SPEC2SHAPE_DATA_DIR=${SPEC2SHAPE_DATA_DIR:-$ROOT/data}
export PYTHONPATH=$ROOT/src${PYTHONPATH:+:$PYTHONPATH}
DATA=$SPEC2SHAPE_DATA_DIR/ict_coma_folds.h5
OUT=outputs/i29; mkdir -p "$OUT/runs" "$OUT/logs"
check_ready() {
HDF5_USE_FILE_LOCKING=FALSE "$PY" - "$DATA" <<'PY'
import sys
from spec2shape.data.store import open_dataset
try:
    with open_dataset(sys.argv[1]) as ds:
        print("yes" if ds.spectra_complete and "folds" in ds._f else "no")
except Exception as err:  # missing or being written
    print(f"no ({type(err).__name__})")
PY
}
# WAIT=S: poll every 5 min for up to S seconds (e.g. while the preparation runs), then start.
deadline=$(( $(date +%s) + ${WAIT:-0} ))
while ready=$(check_ready); [ "$ready" != yes ]; do
  if [ "$(date +%s)" -ge "$deadline" ]; then
    echo "$(date -u +%FT%TZ) $DATA not ready: $ready; not starting (re-run when it is)"; exit 3
  fi
  echo "$(date -u +%FT%TZ) $DATA not ready ($ready); waiting"; sleep 300
done
echo "$(date -u +%FT%TZ) $DATA ready; starting"
[ -f "$OUT/data.sha256" ] || sha256sum "$DATA" > "$OUT/data.sha256"
COMMON=(experiment=ict_coma_mesh data=ict_coma_folds 'callbacks=[default,evaluation,record]'
        '~callbacks.spectrum_estimation_curves' logger=many_loggers trainer.max_epochs=100
        callbacks.record.path="$ROOT/docs/results/ict_coma/runs.csv")
for fold in ${FOLDS:-0 1 2 3 4 5}; do
  for c in ${CONFIGS:-def_rho def_norho auth_rho auth_norho}; do
  for s in ${SEEDS:-1}; do
    extra=()
    case $c in
      auth_*) extra=(model=mesh_mlp_authors);;
      rec) extra=(model=recommended);;
      rec_lin) extra=(model=recommended model.pi.residual=false);;
      rec_none) extra=(model=recommended model.pi.transform=none);;
      rec_rand) extra=(model=recommended model.pi.group_label=null);;
      rec_rm) extra=(model=recommended model.pi.remeshed_rows=true);;
      rec_pc) extra=(model=recommended model.pi.per_component=true);;
      rec_log) extra=(model=recommended model.pi.transform=log);;
    esac
    u=true; case $c in *_norho) u=false;; esac
    name=f${fold}_${c}_s$s${ALPHA:+_a$ALPHA}; dir=$OUT/runs/$name
    [ -n "$ALPHA" ] && extra+=(model.alpha="$ALPHA")
    [ -f "$dir/record.csv" ] && continue
    rm -rf "$dir"
    start=$(date -u +%FT%TZ); t0=$(date +%s); rev=$(git rev-parse --short HEAD)
    OMP_NUM_THREADS=1 nice -n "${NICE:-19}" "$PY" src/train.py "${COMMON[@]}" "${extra[@]}" \
      data.fold=$fold model.use_rho=$u seed=$s data.seed=$s hydra.run.dir="$dir" \
      > "$OUT/logs/$name.log" 2>&1
    rc=$?
    echo -e "$name\t$rc\t$start\t$(date -u +%FT%TZ)\t$(( $(date +%s) - t0 ))\t$rev" >> "$OUT/times.tsv"
  done
  done
done
echo "$(date -u +%FT%TZ) queue done; regenerate the tables: $PY docs/results/ict_coma/tables.py --update docs/results/ict_coma/README.md docs/results/ict_coma/runs.csv"
