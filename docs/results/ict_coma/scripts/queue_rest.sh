#!/bin/bash
# The rest of the 100-epoch COMA-like table, shared by WORKERS parallel workers (default 2,
# one per core): the authors' parametrisation (ρ seeds 2-3, no ρ seeds 1-3), detach_latent
# (ρ trained, not shaping the encoder), k = 15 and k = 60 (default parametrisation, ρ),
# PointNet (experiment=ict_coma_pointnet), then α = 1e-4 (the balance ablation), each seeds 1-3. A run is claimed by creating
# outputs/i20/claims/NAME, so workers never take the same run; finished runs (with
# evaluation/shape_from_spectrum.csv) are skipped, so re-running resumes the queue
# (delete outputs/i20/claims first after an interruption).
R=$(dirname "$0")/run_one.sh
ROOT=$(cd "$(dirname "$0")/../../../.." && pwd)
RUNS=$ROOT/outputs/i20/runs; CLAIMS=$ROOT/outputs/i20/claims; mkdir -p "$RUNS" "$CLAIMS"
MESH=(experiment=ict_coma_mesh 'callbacks=[default,evaluation]' '~callbacks.spectrum_estimation_curves' logger=many_loggers trainer.max_epochs=100)
queue=()
for s in 2 3; do queue+=("c_auth_rho_s$s|model=mesh_mlp_authors model.use_rho=true"); done
for s in 1 2 3; do queue+=("c_auth_norho_s$s|model=mesh_mlp_authors model.use_rho=false"); done
for s in 1 2 3; do queue+=("c_def_detach_s$s|model.use_rho=true model.detach_latent=true"); done
for k in 15 60; do for s in 1 2 3; do queue+=("c_def_k${k}_s$s|model.use_rho=true model.k=$k"); done; done
for s in 1 2 3; do queue+=("pn_def_rho_s$s|POINTNET"); done
# the balance ablation: the paper's α = 1e-4 instead of COMA's balance (1.6e-5), with ρ
for s in 1 2 3; do queue+=("c_def_a1e-4_s$s|model.use_rho=true model.alpha=1e-4"); done
worker() {
  for item in "${queue[@]}"; do
    name=${item%%|*}; args=${item#*|}
    [ -f "$RUNS/$name/evaluation/shape_from_spectrum.csv" ] && continue
    mkdir "$CLAIMS/$name" 2>/dev/null || continue
    s=${name##*_s}
    if [ "$args" = POINTNET ]; then
      set -- experiment=ict_coma_pointnet logger=many_loggers seed=$s data.seed=$s
    else
      # shellcheck disable=SC2086
      set -- "${MESH[@]}" $args seed=$s data.seed=$s
    fi
    rm -rf "${RUNS:?}/$name"
    $R "${NICE:-5}" "$name" "$@"
  done
}
for _ in $(seq "${WORKERS:-2}"); do worker & sleep 5; done
wait
