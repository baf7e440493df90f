#!/usr/bin/env bash
# Set everything up, then run the whole test suite (unit, integration, lint). Extra
# arguments go to pytest, e.g. scripts/test.sh -k ekf
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
source scripts/env.sh
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"  # two pytest workers share two cores
exec .venv/bin/python -m pytest "$@"
