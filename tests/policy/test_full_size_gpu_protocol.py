"""benchmarks/gpu_protocol.sh runs at its dry-run size on the CPU (tiny models, two Euler steps, a 3-step LIBERO
episode): the GPU run is the same script with the full sizes. Its two steps are tested apart, each well under a
minute on a quiet 2-core machine; the LIBERO step only where .venv-libero is ready (scripts/setup_libero.sh)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from lerobot_tag import registry

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "gpu_protocol.sh"
LIBERO_PY = ROOT / ".venv-libero" / "bin" / "python"


def libero_ready() -> bool:
    if not LIBERO_PY.is_file():
        return False
    probe = subprocess.run([str(LIBERO_PY), "-c", "import libero.libero, lerobot_tag"], capture_output=True)
    return probe.returncode == 0


def dry_run(out: Path, *options: str) -> dict:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(
        ["bash", str(SCRIPT), "--dry-run", "--out", str(out), *options],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-3000:]
    return json.loads((out / "summary.json").read_text())


def test_the_gpu_protocols_overhead_step_at_dry_run_size(tmp_path):
    summary = dry_run(tmp_path, "--no-libero")
    assert summary["dry_run"] and summary["libero_eval"] == "skipped"
    assert set(summary["types"]) == set(registry.BUILTIN)
    for name, t in summary["types"].items():
        assert set(t["batch"]) == {"1", "2"}, name
        for per_batch in t["batch"].values():
            assert per_batch["plain_s"] > 0
            assert per_batch["naive two-pass TAG"]["floor"] == 2.0
            assert 1 < per_batch["TAG background, cached"]["floor"] < 2
    runs = [json.loads(p.read_text()) for p in sorted((tmp_path / "overhead").glob("*.json"))]
    assert {(r["model_size"], r["dtype"], r["num_steps"]) for r in runs} == {("tiny", "bfloat16", 2)}


def test_the_gpu_protocols_guided_libero_episode_at_dry_run_size(tmp_path):
    if not libero_ready():
        pytest.skip(".venv-libero is not ready (bash scripts/setup_libero.sh)")
    summary = dry_run(tmp_path, "--only-libero")
    assert summary["libero_eval"] == "ran" and summary["libero_episodes"] == 1
    info = json.loads((tmp_path / "libero_eval" / "eval_info.json").read_text())
    assert info["per_task"][0]["task_group"] == "libero_object" and info["per_task"][0]["task_id"] == 0
