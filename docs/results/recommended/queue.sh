#!/bin/bash
# queue.sh BENCH: the recommended model (issue 32) beside the paper's model, seeds 1-3, 100
# epochs, on one benchmark:
#   synthetic — the embedded default (data=synthetic, the main job's settings);
#   ict_ood   — ICT-FaceKit, 100 identities, test on unseen ones and on identities drawn at
#               twice the training spread (experiment=ict_mesh on the ict_ood.h5 file of
#               docs/results/parametric/, $SPEC2SHAPE_DATA_DIR/ict_ood.h5);
#   ict_face  — the in-distribution ICT split of docs/results/ict/ (1,800 / 100 / 100 shapes,
#               360 training identities; $SPEC2SHAPE_DATA_DIR/ict_face_coma.h5).
# Configurations (CONFIGS): paper (model=mesh_mlp, the default), auth (model=mesh_mlp_authors,
# the authors' preset), rec (model=recommended), rec_lin (π's ridge map alone), rec_none (no
# input transform: model.pi.transform=none), rec_pc (one ridge weight per latent coordinate:
# model.pi.per_component=true), rec_rm (the ridge part also fitted on the re-meshed training
# shapes' spectra: model.pi.remeshed_rows=true; the file must hold some), rec_log (log λ as
# π's input: model.pi.transform=log), rec_best (early stopping: tested with the checkpoint of
# the lowest val/sfs_error, test_ckpt=best). Each run
# appends its record to docs/results/recommended/BENCH_runs.csv (callbacks=record); ict_ood
# runs also append their distribution-shift table (test, ood_identity, ood_expression) to
# BENCH_shift.csv, all at the end of the queue (COLLECT=0: not this queue; the next collects
# every run of the directory).
# Resumable: a run whose directory holds record.csv is skipped. CONFIGS, SEEDS, PYTHON and
# SPEC2SHAPE_DATA_DIR (default data/) may be set.
#   setsid nohup docs/results/recommended/queue.sh synthetic > outputs/i32/synthetic.log 2>&1 &
bench=${1:?usage: queue.sh synthetic|ict_ood|ict_face}
cd "$(dirname "$0")/../../.." || exit 1
ROOT=$PWD
PY=${PYTHON:-.venv/bin/python}
export SPEC2SHAPE_DATA_DIR=${SPEC2SHAPE_DATA_DIR:-$ROOT/data}
export PYTHONPATH=$ROOT/src${PYTHONPATH:+:$PYTHONPATH}
OUT=outputs/i32; mkdir -p "$OUT/runs" "$OUT/logs"
RES=$ROOT/docs/results/recommended
case $bench in
  synthetic) data=();;
  ict_ood) data=(experiment=ict_mesh data.path="$SPEC2SHAPE_DATA_DIR/ict_ood.h5" trainer.max_epochs=100);;
  ict_face) data=(experiment=ict_mesh data.path="$SPEC2SHAPE_DATA_DIR/ict_face_coma.h5" trainer.max_epochs=100);;
  *) echo "unknown benchmark $bench"; exit 2;;
esac
for c in ${CONFIGS:-paper rec rec_lin}; do
  for s in ${SEEDS:-1 2 3}; do
    case $c in
      paper) extra=();;
      auth) extra=(model=mesh_mlp_authors);;
      rec) extra=(model=recommended);;
      rec_lin) extra=(model=recommended model.pi.residual=false);;
      rec_none) extra=(model=recommended model.pi.transform=none);;
      rec_pc) extra=(model=recommended model.pi.per_component=true);;
      rec_rm) extra=(model=recommended model.pi.remeshed_rows=true);;
      rec_log) extra=(model=recommended model.pi.transform=log);;
      rec_best) extra=(model=recommended test_ckpt=best);;
      *) echo "unknown configuration $c"; exit 2;;
    esac
    name=${bench}_${c}_s$s; dir=$OUT/runs/$name
    [ -f "$dir/record.csv" ] && continue
    rm -rf "$dir"
    OMP_NUM_THREADS=1 "$PY" src/train.py "${data[@]}" "${extra[@]}" seed=$s data.seed=$s \
      'callbacks=[default,evaluation,record]' logger=many_loggers \
      callbacks.record.path="$RES/${bench}_runs.csv" \
      hydra.run.dir="$dir" > "$OUT/logs/$name.log" 2>&1
    rc=$?
    echo -e "$name\t$rc\t$(date -u +%FT%TZ)" >> "$OUT/times.tsv"
  done
done
# The shift tables are appended after the whole queue: a tracked file modified while the next
# run starts would mark that run's record dirty (its record file alone is ignored).
if [ "$bench" = ict_ood ] && [ "${COLLECT:-1}" = 1 ]; then
  for dir in "$OUT"/runs/ict_ood_*; do
    if [ -f "$dir/record.csv" ] && [ -f "$dir/evaluation/distribution_shift.csv" ] \
        && [ ! -f "$dir/shift_collected" ]; then
      "$PY" "$RES/collect_shift.py" "$dir" "$RES/${bench}_shift.csv" && touch "$dir/shift_collected"
    fi
  done
fi
