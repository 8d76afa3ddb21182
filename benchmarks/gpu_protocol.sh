#!/usr/bin/env bash
# The GPU protocol, offline, for one H100 / H200 in under ten minutes:
#   1. the full-size guidance overhead of tag_pi0, tag_pi05 and tag_smolvla in bfloat16 at batch 1 and 8
#      (benchmarks/full_size.py: plain vs TAG background / black / erase vs the naive two-pass, beside the
#      FLOP floor; the goal is guided <= 1.15x plain at batch 1);
#   2. one guided lerobot-eval episode on tag_libero (libero_object task 0, uncond_mode=background, w = 1.25)
#      with a full-size tag_pi05 of random weights (it will not succeed: this checks that the full-size guided
#      policy runs inside LeRobot's evaluation and how long an episode takes).
# Every model is built with random weights and the offline options (docs/policy.md, "Full size offline"), so
# nothing is fetched. It needs the project's venvs: .venv (bash scripts/setup.sh) and, for step 2,
# .venv-libero (bash scripts/setup_libero.sh); PY= and LIBERO_PY= name other interpreters.
#
#   bash benchmarks/gpu_protocol.sh                 # on the GPU machine
#   bash benchmarks/gpu_protocol.sh --dry-run       # the same steps at the tiny size on the CPU (seconds, not minutes)
#   options: --out DIR (default outputs/gpu_protocol), --no-libero (step 1 only), --only-libero (step 2 only)
#
# Writes DIR/overhead/*.json (one per type), DIR/libero_eval/eval_info.json, DIR/summary.json and the logs.
# tests/policy/test_full_size_gpu_protocol.py runs --dry-run in CI.
set -euo pipefail
cd "$(dirname "$0")/.."

DRY=0
LIBERO=1
OVERHEAD=1
OUT=outputs/gpu_protocol
while [ "$#" -gt 0 ]; do
    case "$1" in
        --dry-run) DRY=1 ;;
        --no-libero) LIBERO=0 ;;
        --only-libero) OVERHEAD=0 ;;
        --out) OUT="$2"; shift ;;
        *) echo "unknown option $1 (--dry-run, --no-libero, --only-libero, --out DIR)" >&2; exit 2 ;;
    esac
    shift
done
PY="${PY:-.venv/bin/python}"
LIBERO_PY="${LIBERO_PY:-.venv-libero/bin/python}"
export HF_HUB_OFFLINE=1 MUJOCO_GL="${MUJOCO_GL:-egl}" TOKENIZERS_PARALLELISM=false PYTHONUNBUFFERED=1

if [ "$DRY" -eq 1 ]; then
    # tiny models on the CPU, two Euler steps, one timed round, a 3-step episode
    SIZE=tiny DEVICE=cpu STEPS=2 ROUNDS=1 WARMUP=0 BATCHES="1 2" CHUNK=(--chunk-size 4)
    EVAL_POLICY=(--policy.model_size=tiny --policy.chunk_size=4 --policy.n_action_steps=4)
    EVAL_ENV=(--env.episode_length=3 --env.observation_height=96 --env.observation_width=96)
else
    # LeRobot's defaults: 10 Euler steps, chunk 50; five timed rounds after two warm-up calls per case
    SIZE=full DEVICE=cuda STEPS=10 ROUNDS=5 WARMUP=2 BATCHES="1 8" CHUNK=()
    EVAL_POLICY=(--policy.model_size=full --policy.tokenizer_name=lerobot_tag/offline-paligemma-word-tokenizer)
    EVAL_ENV=()
fi
mkdir -p "$OUT"
start=$(date +%s)

if [ "$OVERHEAD" -eq 1 ]; then
    echo "== 1. guidance overhead, $SIZE size, bfloat16, batch $BATCHES on $DEVICE"
    rm -rf "$OUT/overhead"
    # shellcheck disable=SC2086
    "$PY" benchmarks/full_size.py --policy all --size "$SIZE" --device "$DEVICE" --dtype bfloat16 \
        --batch-size $BATCHES --steps "$STEPS" --rounds "$ROUNDS" --warmup "$WARMUP" "${CHUNK[@]}" \
        --out "$OUT/overhead" 2>&1 | tee "$OUT/overhead.log"
fi
overhead_s=$(( $(date +%s) - start ))

libero_status=skipped
if [ "$LIBERO" -eq 1 ]; then
    if "$LIBERO_PY" -c "import libero.libero, lerobot_tag" >/dev/null 2>&1; then
        echo "== 2. one guided lerobot-eval episode on tag_libero, $SIZE tag_pi05, bfloat16"
        rm -rf "$OUT/libero_eval"
        "$(dirname "$LIBERO_PY")/lerobot-eval" --policy.type=tag_pi05 "${EVAL_POLICY[@]}" \
            --policy.device="$DEVICE" --policy.dtype=bfloat16 --policy.num_inference_steps="$STEPS" \
            --policy.guidance_scale=1.25 --policy.uncond_mode=background --policy.push_to_hub=false \
            --env.type=tag_libero --env.task=libero_object '--env.task_ids=[0]' --env.background=true "${EVAL_ENV[@]}" \
            --eval.n_episodes=1 --eval.batch_size=1 --eval.use_async_envs=false \
            --output_dir="$OUT/libero_eval" 2>&1 | tee "$OUT/libero_eval.log"
        libero_status=ran
    else
        echo "== 2. skipped: $LIBERO_PY cannot import libero.libero and lerobot_tag (bash scripts/setup_libero.sh)"
    fi
fi
total_s=$(( $(date +%s) - start ))

"$PY" - "$OUT" "$libero_status" "$overhead_s" "$total_s" "$DRY" <<'EOF'
import json, sys
from pathlib import Path

out, libero_status, overhead_s, total_s = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
dry = sys.argv[5] == "1"
GOAL = 1.15
summary = {"dry_run": dry, "overhead_s": overhead_s, "total_s": total_s, "libero_eval": libero_status, "types": {}}
for path in sorted((out / "overhead").glob("*.json")):
    run = json.loads(path.read_text())
    per_batch = {}
    for timing in run["runs"]:
        res = timing["results"]
        per_batch[str(timing["batch_size"])] = {
            "plain_s": res["plain (w = 1)"]["median_s"],
            **{case: {"ratio": r["ratio_vs_plain"], "floor": r["floor"]} for case, r in res.items() if case != "plain (w = 1)"},
        }
    b1 = per_batch["1"]["TAG background, cached"]["ratio"]
    summary["types"][run["policy_type"]] = {"device": run["machine"].get("gpu", run["device"]), "batch": per_batch,
                                            "background_ratio_b1": b1, "goal_met_b1": b1 <= GOAL}
    line = ", ".join(f"batch {b}: {v['TAG background, cached']['ratio']:.2f}x (floor {v['TAG background, cached']['floor']:.2f})"
                     for b, v in per_batch.items())
    verdict = "(dry run: tiny models on the CPU, the goal is the GPU's)" if dry else ("met" if b1 <= GOAL else "NOT met")
    print(f"{run['policy_type']}: TAG background vs plain {line}; goal <= {GOAL}x at batch 1: {verdict}")
if libero_status == "ran":
    info = json.loads((out / "libero_eval" / "eval_info.json").read_text())
    summary["libero_episodes"] = info["overall"]["n_episodes"]
    summary["libero_eval_s"] = info["overall"].get("eval_s")
    print(f"tag_libero: {info['overall']['n_episodes']} guided episode(s), success {info['overall']['pc_success']}%")
(out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
print(f"protocol done in {total_s} s (overhead {overhead_s} s); summary in {out / 'summary.json'}")
EOF
