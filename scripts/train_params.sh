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
#   panasonic        params/panasonic_18650pf/{cell,qr}.yaml and residual.pt: temperature tables from
#                    Cycle 1-4 at five temperatures, Q/R and a streaming GRU validated on NN (full and
#                    mid-run starts); US06/HWFET held out
#   flat-ocv         params/flat_ocv/{cell,qr}.yaml (hysteresis model) and {cell,qr}_no_hysteresis.yaml
#                    (the same recipe without it), from the synthetic LFP-like family's C/20 OCV test
#                    and fit-seed drive records; its held-out seed is scripts/flat_ocv.py's test
#   benchmarks       results/synthetic, results/nasa, results/panasonic and results/flat_ocv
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
    "${DOSOC[@]}" train residual --stride 10 --val-stride 10 --batch-size 64 "$@"
  fi
}

synthetic() {
  "${DOSOC[@]}" profile synthetic -o params/synthetic
  "${DOSOC[@]}" train qr --dataset synthetic --cell params/synthetic/cell.yaml --soc-bounds 0.01 0.99 \
    -o params/synthetic/qr.yaml
  residual --dataset synthetic --cell params/synthetic/cell.yaml --qr params/synthetic/qr.yaml \
    -o params/synthetic/residual.pt
}

# The NASA cells' temperature follows their SOC (R^2 0.92-0.96: they heat as they discharge), so no
# temperature law of the resistances can be measured on them. The assumed one (3000 K) made every
# fold's voltage fit worse (27.9 -> 33.3 mV on B0005's; 500 K: 29.1, 1000 K: 30.0) and left LOBO at
# 0.266 %: the shipped NASA profiles hold their resistances constant (--activation-k 0).
nasa_folds() {
  for cell in "${CELLS[@]}"; do
    local dir="params/nasa/folds/$cell"
    "${DOSOC[@]}" identify --dataset nasa --test-cell "$cell" --activation-k 0 --name "nasa-lobo-$cell" \
      -o "$dir/cell.yaml"
    "${DOSOC[@]}" train qr --dataset nasa --test-cell "$cell" --cell "$dir/cell.yaml" --soc-bounds 0 1 --init grid \
      -o "$dir/qr.yaml"
    residual --dataset nasa --test-cell "$cell" --cell "$dir/cell.yaml" --qr "$dir/qr.yaml" \
      --features "${NASA_FEATURES[@]}" -o "$dir/residual.pt"
  done
}

nasa() {
  "${DOSOC[@]}" identify --dataset nasa --activation-k 0 --name nasa-18650 -o params/nasa/cell.yaml
  "${DOSOC[@]}" train qr --dataset nasa --cell params/nasa/cell.yaml --soc-bounds 0 1 --init grid -o params/nasa/qr.yaml
  residual --dataset nasa --cell params/nasa/cell.yaml --qr params/nasa/qr.yaml --features "${NASA_FEATURES[@]}" \
    -o params/nasa/residual.pt
}

panasonic() {
  # Fit on Cycle 1-4 at every temperature, validate on NN; US06 and HWFET are the benchmark's test.
  local fit=out/panasonic_fit
  mkdir -p "$fit"
  for profile in Cycle_1 Cycle_2 Cycle_3 Cycle_4; do
    "${DOSOC[@]}" data panasonic --profile "$profile" -o "$fit/train_$profile.csv.gz"
  done
  "${DOSOC[@]}" data panasonic --profile NN -o "$fit/val_NN.csv.gz"
  "${DOSOC[@]}" identify --train "$fit"/train_*.csv.gz --val "$fit/val_NN.csv.gz" --capacity-ah 2.9 \
    --by-temperature drive --name panasonic-18650pf -o params/panasonic_18650pf/cell.yaml
  "${DOSOC[@]}" train qr --train "$fit"/train_*.csv.gz --val "$fit/val_NN.csv.gz" \
    --cell params/panasonic_18650pf/cell.yaml --soc-bounds 0 1 --init grid --epochs 30 --mid-starts 1 \
    --load-noise 1.0 --innovation-noise-gain auto --p0-known-soc 1e-8 --resolution-gate-v 0.002 \
    -o params/panasonic_18650pf/qr.yaml
  # soc_std calibrated on every fit-set record (NN alone is gentler than the held-out cycles), the band
  # chosen for its worst-covered record: the cold records are where the one-RC model errs most.
  "${DOSOC[@]}" train calibrate --train "$fit"/train_*.csv.gz --val "$fit/val_NN.csv.gz" --include-train --choose worst-record \
    --mid-starts 1 --cell params/panasonic_18650pf/cell.yaml --qr params/panasonic_18650pf/qr.yaml \
    -o params/panasonic_18650pf/qr.yaml
  # The streaming residual network, on full and mid-run starts (the DO-EKF's error is in the latter).
  mkdir -p "$fit/train_mid" "$fit/val_mid"
  for profile in Cycle_1 Cycle_2 Cycle_3 Cycle_4; do
    "${DOSOC[@]}" data panasonic --profile "$profile" --start mid -o "$fit/train_mid/$profile.csv.gz"
  done
  "${DOSOC[@]}" data panasonic --profile NN --start mid -o "$fit/val_mid/NN.csv.gz"
  # More starts for the network: the training cycles also cut at 10, 35 and 50 % of their rows.
  local fractions=(0.1 0.35 0.5) more=()
  for fraction in "${fractions[@]}"; do
    mkdir -p "$fit/train_mid_f$fraction"
    for profile in Cycle_1 Cycle_2 Cycle_3 Cycle_4; do
      "${DOSOC[@]}" data panasonic --profile "$profile" --start mid --mid-fraction "$fraction" \
        -o "$fit/train_mid_f$fraction/$profile.csv.gz"
    done
    more+=("$fit/train_mid_f$fraction")
  done
  if [[ "$SKIP_RESIDUAL" == 1 ]]; then
    echo "skipping (DOSOC_SKIP_RESIDUAL=1): the Panasonic residual network" >&2
  else
    # --clip 0.06: the filter's cold mid-run error is 4-7 points, beyond the paper's 3-point bound.
    "${DOSOC[@]}" train residual --arch gru --train "$fit"/train_*.csv.gz "$fit/train_mid" "${more[@]}" \
      --val "$fit/val_NN.csv.gz" "$fit/val_mid" --cell params/panasonic_18650pf/cell.yaml \
      --qr params/panasonic_18650pf/qr.yaml --min-filter-soc-std 0.001 --clip 0.06 \
      -o params/panasonic_18650pf/residual.pt
  fi
}

flat_ocv() {
  local fit=out/flat_ocv_fit dir=params/flat_ocv
  mkdir -p "$fit" "$dir"
  for set in ocv-test fit val; do
    "${DOSOC[@]}" data flat-ocv --set "$set" -o "$fit/$set.csv.gz"
  done
  local data=(--train "$fit/ocv-test.csv.gz" "$fit/fit.csv.gz" --val "$fit/val.csv.gz" --capacity-ah 2.5)
  "${DOSOC[@]}" identify "${data[@]}" --hysteresis --name flat-ocv-lfp -o "$dir/cell.yaml"
  "${DOSOC[@]}" identify "${data[@]}" --name flat-ocv-lfp-no-hysteresis -o "$dir/cell_no_hysteresis.yaml"
  for model in "" _no_hysteresis; do
    "${DOSOC[@]}" train qr --train "$fit/fit.csv.gz" --val "$fit/val.csv.gz" --cell "$dir/cell$model.yaml" \
      --init grid --mid-starts 2 --innovation-noise-gain auto -o "$dir/qr$model.yaml"
  done
}

benchmarks() {
  "${DOSOC[@]}" benchmark synthetic -o results/synthetic
  "${DOSOC[@]}" benchmark nasa -o results/nasa
  "${DOSOC[@]}" benchmark panasonic -o results/panasonic
  .venv/bin/python scripts/flat_ocv.py -o results/flat_ocv
}

stages=("$@")
[[ ${#stages[@]} -gt 0 ]] || stages=(synthetic nasa-folds nasa panasonic flat-ocv benchmarks)
for stage in "${stages[@]}"; do
  case "$stage" in
    synthetic) synthetic ;;
    nasa-folds) nasa_folds ;;
    nasa) nasa ;;
    panasonic) panasonic ;;
    flat-ocv) flat_ocv ;;
    benchmarks) benchmarks ;;
    *) echo "unknown stage '$stage' (synthetic, nasa-folds, nasa, panasonic, flat-ocv, benchmarks)" >&2; exit 2 ;;
  esac
done
