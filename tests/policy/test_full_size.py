"""Correctness at full size, random weights, offline: off by default (CI's ``bash scripts/test.sh`` skips it).

    LEROBOT_TAG_FULL_SIZE=1 HF_HUB_OFFLINE=1 .venv/bin/python -m pytest -q tests/policy/test_full_size.py

Each check is ``benchmarks/full_size.py`` in its own process, one after the other (a float32 tag_pi0 or
tag_pi05 peaks at about 17 GB of RAM; check ``free -g`` first and run nothing else that is large):

- ``--check`` (float32, 2 Euler steps): w = 1 is LeRobot's own chunk (the base policy's method on the same
  module and weights), ``torch.equal``; a guided chunk (background, w = 1.25) equals the type's two-pass
  reference up to float rounding (the 2B batch reduces in another order than two batches of B);
- ``--first-step`` (bfloat16): a LeRobot ``PI0Policy`` / ``PI05Policy`` saved with LeRobot's
  ``save_pretrained`` and its processors, converted, loaded strictly as the TAG type, gives LeRobot's chunk
  at w = 1 bit for bit.

Measured once on a 2-core CPU with 24 GB (load, times and the diffs are in
benchmarks/results/full_size/*_check.json and *_first_step.json, rendered in docs/policy.md).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "full_size.py"
ENABLED = os.environ.get("LEROBOT_TAG_FULL_SIZE") == "1"

pytestmark = pytest.mark.skipif(
    not ENABLED, reason="full-size runs (about 17 GB of RAM, minutes each): set LEROBOT_TAG_FULL_SIZE=1"
)

# float rounding between one 2B batch and two batches of B, relative to the largest action
GUIDED_RTOL = 1e-4


def run(tmp_path: Path, *args: str) -> dict:
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), *args, "--out", str(tmp_path), "--workdir", str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=3600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (path,) = tmp_path.glob("*.json")
    return json.loads(path.read_text())


@pytest.mark.parametrize("policy_type", ["tag_pi0", "tag_pi05", "tag_smolvla"])
def test_full_size_w1_is_lerobots_chunk_and_guidance_is_the_two_pass(policy_type, tmp_path):
    out = run(tmp_path, "--policy", policy_type, "--check")
    assert out["dtype"] == "float32" and out["num_steps"] == 2
    c = out["check"]
    assert c["w1_equal"], c
    assert c["finite"] and c["guided_differs_from_plain"], c
    assert c["guided_max_abs_diff"] <= GUIDED_RTOL * c["guided_max_abs_value"], c


@pytest.mark.parametrize("policy_type", ["tag_pi0", "tag_pi05"])
def test_a_lerobot_checkpoint_converts_and_gives_lerobots_chunk_at_w1(policy_type, tmp_path):
    out = run(tmp_path, "--policy", policy_type, "--first-step")
    r = out["first_step"]["result"]
    assert r["tokens_equal"] and r["state_equal"], r
    assert r["chunk_equal_w1"] and r["actions_equal_w1"], r
    assert r["guided_finite"] and r["guided_differs"], r
    assert "CounterfactualSwapProcessorStep" in r["tag_preprocessor_steps"]
