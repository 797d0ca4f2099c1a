#!/usr/bin/env bash
# Creates bench/peer/.venv with NumPy and SciPy (from PyPI).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
python3 -m venv "$here/.venv"
"$here/.venv/bin/pip" install --quiet numpy scipy
echo "peer environment ready: $here/.venv"
