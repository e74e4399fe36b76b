#!/bin/bash
# run_one.sh NICE NAME [hydra overrides...]: one training run of the committed code, logged.
nice_level=$1; name=$2; shift 2
cd /work/wt-20
start=$(date -u +%H:%M:%S); t0=$(date +%s)
OMP_NUM_THREADS=1 PYTHONPATH=/work/wt-20/src SPEC2SHAPE_DATA_DIR=/work/data \
  nice -n "$nice_level" /work/main/.venv/bin/python src/train.py "$@" \
  hydra.run.dir=/work/wt-20/outputs/i20/runs/$name > /work/wt-20/outputs/i20/logs/$name.log 2>&1
rc=$?
echo -e "$name\t$rc\t$start\t$(date -u +%H:%M:%S)\t$(( $(date +%s) - t0 ))\t$(git rev-parse --short HEAD)\t$*" >> /work/wt-20/outputs/i20/times.tsv
