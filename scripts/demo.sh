#!/usr/bin/env bash
# Set everything up, then run the main job: the ROS 2 bringup plays 20 NASA B0005 discharge
# cycles from bags/ faster than real time through the DO-EKF, the theta0 EKF and the residual
# node, records the run to MCAP, prints the RMSE of each estimator and plots the SOC traces.
# The parameters are those of the B0005 leave-one-battery-out fold: fitted without B0005.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
mkdir -p out
rm -rf out/bringup_nasa_B0005
FOLD=params/nasa/folds/B0005
.venv/bin/bringup --bag bags/nasa_B0005 --cell "$FOLD/cell.yaml" --qr "$FOLD/qr.yaml" --model "$FOLD/residual.pt" \
  --record out/bringup_nasa_B0005 --plot out/bringup_nasa_B0005_soc.png
