#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite offline, with headless MuJoCo rendering. With no
# arguments it also runs the LIBERO tests, in their own venv (.venv-libero: LIBERO pins mujoco<4 and
# robosuite 1.4, see docs/libero.md); with arguments, only pytest in .venv with those arguments.
set -uo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh || exit 1
export HF_HUB_OFFLINE=1 MUJOCO_GL="${MUJOCO_GL:-egl}" TOKENIZERS_PARALLELISM=false
if [ "$#" -gt 0 ]; then
    exec .venv/bin/python -m pytest -q "$@"
fi
# .venv-libero installs (mostly unpacking torch and LIBERO's assets, a few minutes) while the main suite runs.
setup_log=$(mktemp)
bash scripts/setup_libero.sh > "$setup_log" 2>&1 &
libero_setup=$!
rc=0
# One pytest worker per core, each torch at one thread (two-thread workers on two cores wait on each other):
# the suite in about two thirds of the time on the 2-core CI machine (22 min 11 s serially, 14 min 58 s).
OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}" .venv/bin/python -m pytest -q -n auto || rc=$?
libero_rc=0
wait "$libero_setup" || libero_rc=$?
cat "$setup_log"
if [ "$libero_rc" -eq 0 ]; then
    # a worker per core, each test file on one worker (its module fixtures build a LIBERO scene once)
    OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}" bash scripts/test_libero.sh -n auto --dist loadfile || libero_rc=$?
fi
[ "$rc" -ne 0 ] && exit "$rc"
exit "$libero_rc"
