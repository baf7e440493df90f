#!/usr/bin/env bash
# Set everything up, then run the main job: estimate SOC for a shipped NASA cycle file.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
mkdir -p out
.venv/bin/dosoc estimate examples/nasa_B0005_cycles.csv -o out/nasa_B0005_estimates.csv \
  --cell params/nasa/cell.yaml --qr params/nasa/qr.yaml
