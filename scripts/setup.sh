#!/usr/bin/env bash
# Create (or update) the project's virtual environment in .venv.
# PyTorch goes first, pinned to the CPU build 2.13.0, then the project with the given extras:
#   bash scripts/setup.sh                 # runtime only
#   bash scripts/setup.sh dev,raytracing  # + test tools + Sionna RT
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-}"
python="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$python" -m venv .venv
fi
.venv/bin/python - <<'PY' || { echo "error: Python >= 3.11 is required" >&2; exit 1; }
import sys
sys.exit(0 if sys.version_info >= (3, 11) else 1)
PY
if ! .venv/bin/python -c "import torch" 2>/dev/null; then
  .venv/bin/pip install --quiet --disable-pip-version-check torch==2.13.0
fi
.venv/bin/pip install --quiet --disable-pip-version-check -e ".${extras:+[$extras]}"
