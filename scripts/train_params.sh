#!/usr/bin/env bash
# Regenerate every shipped file under params/ with the project's own commands, in order.
#
#   scripts/train_params.sh [STAGE ...]
#
# Stages (default: all of them, in this order):
#   synthetic        params/synthetic/{cell,cell_reference,qr}.yaml and residual.pt
#   nasa-folds       params/nasa/folds/<TESTCELL>/{cell,qr}.yaml and residual.pt, one LOBO fold per
#                    NASA cell, each fitted on the other three cells only (what `dosoc benchmark nasa` reads)
#   nasa             params/nasa/{cell,qr}.yaml and residual.pt, fitted on all four cells (deployment)
#   benchmarks       results/synthetic and results/nasa from the files above
#
# Set DOSOC_SKIP_RESIDUAL=1 to skip the residual networks (the slow part: minutes each on 2 cores),
# DOSOC_CELLS="B0005 B0006" to make only those folds (two shells can then share the work).
# Each file records the command that wrote it; README quotes these commands.
#
# The NASA networks use the features that carry no cell's absolute voltage, temperature or
# resistance level: at the same SOC and SOH, B0006's voltage lies 25-55 mV below the other
# cells', and a network fed those levels corrects a held-out cell by its offset (docs/training.md).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
DOSOC=(.venv/bin/python -m dosoc_ros.cli)
read -r -a CELLS <<< "${DOSOC_CELLS:-B0005 B0006 B0007 B0018}"
NASA_FEATURES=(current_a soh soh_delta time_norm dv_dt_v_per_s di_dt_a_per_s discharged_ah soc_do)
SKIP_RESIDUAL="${DOSOC_SKIP_RESIDUAL:-0}"

residual() {
  if [[ "$SKIP_RESIDUAL" == 1 ]]; then
    echo "skipping (DOSOC_SKIP_RESIDUAL=1): dosoc train residual $*" >&2
  else
    "${DOSOC[@]}" train residual "$@"
  fi
}

synthetic() {
  "${DOSOC[@]}" profile synthetic -o params/synthetic
  "${DOSOC[@]}" train qr --dataset synthetic --cell params/synthetic/cell.yaml --soc-bounds 0.01 0.99 \
    -o params/synthetic/qr.yaml
  residual --dataset synthetic --cell params/synthetic/cell.yaml --qr params/synthetic/qr.yaml \
    -o params/synthetic/residual.pt
}

nasa_folds() {
  for cell in "${CELLS[@]}"; do
    local dir="params/nasa/folds/$cell"
    "${DOSOC[@]}" identify --dataset nasa --test-cell "$cell" --name "nasa-lobo-$cell" -o "$dir/cell.yaml"
    "${DOSOC[@]}" train qr --dataset nasa --test-cell "$cell" --cell "$dir/cell.yaml" --soc-bounds 0 1 --init grid \
      -o "$dir/qr.yaml"
    residual --dataset nasa --test-cell "$cell" --cell "$dir/cell.yaml" --qr "$dir/qr.yaml" \
      --features "${NASA_FEATURES[@]}" -o "$dir/residual.pt"
  done
}

nasa() {
  "${DOSOC[@]}" identify --dataset nasa --name nasa-18650 -o params/nasa/cell.yaml
  "${DOSOC[@]}" train qr --dataset nasa --cell params/nasa/cell.yaml --soc-bounds 0 1 --init grid -o params/nasa/qr.yaml
  residual --dataset nasa --cell params/nasa/cell.yaml --qr params/nasa/qr.yaml --features "${NASA_FEATURES[@]}" \
    -o params/nasa/residual.pt
}

benchmarks() {
  "${DOSOC[@]}" benchmark synthetic -o results/synthetic
  "${DOSOC[@]}" benchmark nasa -o results/nasa
}

stages=("$@")
[[ ${#stages[@]} -gt 0 ]] || stages=(synthetic nasa-folds nasa benchmarks)
for stage in "${stages[@]}"; do
  case "$stage" in
    synthetic) synthetic ;;
    nasa-folds) nasa_folds ;;
    nasa) nasa ;;
    benchmarks) benchmarks ;;
    *) echo "unknown stage '$stage' (synthetic, nasa-folds, nasa, benchmarks)" >&2; exit 2 ;;
  esac
done
