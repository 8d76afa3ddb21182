#!/usr/bin/env bash
# Make .venv (Python 3.12) at the repository root and install the package with its test extras.
# Idempotent: a second run only re-installs the package itself.
set -euo pipefail
cd "$(dirname "$0")/.."

find_python312() {
    for candidate in python3.12 /usr/bin/python3.12 /usr/local/bin/python3.12 \
        "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.12*/bin/python3.12; do
        if command -v "$candidate" >/dev/null 2>&1 && "$candidate" -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null; then
            command -v "$candidate"
            return 0
        fi
    done
    echo "error: Python 3.12 not found (lerobot 0.6 needs it); install python3.12 and rerun." >&2
    return 1
}

if [ ! -x .venv/bin/python ]; then
    PY=$(find_python312)
    echo "creating .venv with $PY"
    "$PY" -m venv .venv
    .venv/bin/python -m pip install --quiet --upgrade pip
fi
if ! .venv/bin/python -c 'import lerobot, mujoco, pytest' 2>/dev/null; then
    echo "installing dependencies (lerobot[pi,dataset] pulls torch, about 3 GB; a few minutes)"
fi
.venv/bin/python -m pip install --quiet -e ".[test]"
echo "setup done: $(.venv/bin/python -c 'import lerobot, torch; print("lerobot", lerobot.__version__, "torch", torch.__version__)')"
