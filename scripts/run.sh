#!/usr/bin/env bash
# Set up and start RigCal on the virtual rig with SQLite (data in ./data), at http://127.0.0.1:8000/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/rigcal serve "$@"
