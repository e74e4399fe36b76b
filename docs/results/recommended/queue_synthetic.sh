#!/bin/bash
# queue_synthetic.sh: the recommended model (issue 32) on the embedded default (data=synthetic,
# 100 epochs, the main job's settings) beside the paper's model, seeds 1-3:
#   paper (model=mesh_mlp, the default), rec (model=recommended), rec_lin (π's ridge map alone).
# Each run appends its record to docs/results/recommended/synthetic_runs.csv (callbacks=record).
# Resumable: a run whose directory holds record.csv is skipped. CONFIGS, SEEDS, PYTHON and
# SPEC2SHAPE_DATA_DIR (default data/; the file is generated there on first use) may be set.
#   setsid nohup docs/results/recommended/queue_synthetic.sh > outputs/i32/queue_synthetic.log 2>&1 &
cd "$(dirname "$0")/../../.." || exit 1
ROOT=$PWD
PY=${PYTHON:-.venv/bin/python}
export SPEC2SHAPE_DATA_DIR=${SPEC2SHAPE_DATA_DIR:-$ROOT/data}
export PYTHONPATH=$ROOT/src${PYTHONPATH:+:$PYTHONPATH}
OUT=outputs/i32; mkdir -p "$OUT/runs" "$OUT/logs"
for c in ${CONFIGS:-paper rec rec_lin}; do
  for s in ${SEEDS:-1 2 3}; do
    case $c in
      paper) extra=();;
      rec) extra=(model=recommended);;
      rec_lin) extra=(model=recommended model.pi.residual=false);;
      *) echo "unknown configuration $c"; exit 2;;
    esac
    name=syn_${c}_s$s; dir=$OUT/runs/$name
    [ -f "$dir/record.csv" ] && continue
    rm -rf "$dir"
    OMP_NUM_THREADS=1 "$PY" src/train.py "${extra[@]}" seed=$s data.seed=$s \
      'callbacks=[default,evaluation,record]' logger=many_loggers \
      callbacks.record.path="$ROOT/docs/results/recommended/synthetic_runs.csv" \
      hydra.run.dir="$dir" > "$OUT/logs/$name.log" 2>&1
    echo -e "$name\t$?\t$(date -u +%FT%TZ)" >> "$OUT/times.tsv"
  done
done
