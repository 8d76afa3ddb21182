#!/usr/bin/env bash
# The main job: set up (if needed), then run the demo of tag_pi0 with and without guidance on the
# built-in tag_clutter env. Extra arguments go to lerobot-tag-demo (see --help).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export HF_HUB_OFFLINE=1 MUJOCO_GL="${MUJOCO_GL:-egl}" TOKENIZERS_PARALLELISM=false
exec .venv/bin/lerobot-tag-demo "$@"
