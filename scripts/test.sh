#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite offline, with headless MuJoCo rendering.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export HF_HUB_OFFLINE=1 MUJOCO_GL="${MUJOCO_GL:-egl}" TOKENIZERS_PARALLELISM=false
exec .venv/bin/python -m pytest -q "$@"
