#!/bin/bash
# run_one.sh NICE NAME [hydra overrides...]: one training run of the committed code, logged.
# Runs from the repository root into outputs/i20/runs/NAME (log outputs/i20/logs/NAME.log) and
# appends "name rc start end seconds commit overrides" to outputs/i20/times.tsv.
# PYTHON (default .venv/bin/python) and SPEC2SHAPE_DATA_DIR (default data/) may be set.
nice_level=$1; name=$2; shift 2
cd "$(dirname "$0")/../../../.." || exit 1
OUT=outputs/i20; mkdir -p "$OUT/runs" "$OUT/logs"
start=$(date -u +%H:%M:%S); t0=$(date +%s)
OMP_NUM_THREADS=1 SPEC2SHAPE_DATA_DIR=${SPEC2SHAPE_DATA_DIR:-data} \
  nice -n "$nice_level" "${PYTHON:-.venv/bin/python}" src/train.py "$@" \
  hydra.run.dir="$OUT/runs/$name" > "$OUT/logs/$name.log" 2>&1
rc=$?
echo -e "$name\t$rc\t$start\t$(date -u +%H:%M:%S)\t$(( $(date +%s) - t0 ))\t$(git rev-parse --short HEAD)\t$*" >> "$OUT/times.tsv"
