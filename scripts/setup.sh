#!/usr/bin/env bash
# Make .venv (Python 3.12) at the repository root and install the package with its test extras.
# Idempotent: a second run only re-installs the package itself.
set -euo pipefail
cd "$(dirname "$0")/.."

source scripts/find_python312.sh

# System libraries: Mesa EGL for headless MuJoCo, FFmpeg for torchcodec's video decoding (LeRobot
# falls back to the slower pyav without it). Installed only where missing, as root with apt-get.
system_packages() {
    local missing=() libs
    libs=$(ldconfig -p 2>/dev/null || true)
    grep -q 'libEGL.so.1' <<<"$libs" || missing+=(libegl1 libgl1 libglx-mesa0 libgles2)
    grep -q 'libavutil.so.5[6-9]' <<<"$libs" || missing+=(ffmpeg)
    [ ${#missing[@]} -eq 0 ] && return 0
    if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "installing system packages: ${missing[*]}"
        export DEBIAN_FRONTEND=noninteractive
        (apt-get update -qq && apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null) \
            || echo "warning: could not install ${missing[*]}; continuing"
    else
        echo "note: missing system packages ${missing[*]} (install them for headless rendering / fast video decoding)"
    fi
}
system_packages

if [ ! -x .venv/bin/python ]; then
    PY=$(find_python312)
    echo "creating .venv with $PY"
    "$PY" -m venv .venv
    .venv/bin/python -m pip install --quiet --upgrade pip
fi
if ! .venv/bin/python -c 'import lerobot, mujoco, pytest' 2>/dev/null; then
    echo "installing dependencies (lerobot[pi,dataset] pulls torch, about 3 GB; a few minutes)"
fi
if ! .venv/bin/python -m pip install --quiet -e ".[test,experiment]" > .venv/pip-install.log 2>&1; then
    cat .venv/pip-install.log
    echo "error: installing the package failed (log above, also in .venv/pip-install.log)" >&2
    exit 1
fi
echo "setup done: $(.venv/bin/python -c 'import lerobot, torch; print("lerobot", lerobot.__version__, "torch", torch.__version__)')"
