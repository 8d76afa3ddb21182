#!/usr/bin/env bash
# The main job: set up (if needed), then run the demo of tag_pi0 with and without guidance on the
# built-in tag_clutter env. Extra arguments go to lerobot-tag-demo (see --help).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export HF_HUB_OFFLINE=1 MUJOCO_GL="${MUJOCO_GL:-egl}" TOKENIZERS_PARALLELISM=false
# The repository ships a small trained checkpoint (see checkpoints/README.md); without it, or with
# --checkpoint given, the demo records and trains its own (briefly) or uses the given one.
SHIPPED=checkpoints/tag_pi0_tiny_reach
if [ -f "$SHIPPED/model.safetensors" ] && [[ " $* " != *" --checkpoint"* ]]; then
    set -- --checkpoint "$SHIPPED" "$@"
fi
exec .venv/bin/lerobot-tag-demo "$@"
