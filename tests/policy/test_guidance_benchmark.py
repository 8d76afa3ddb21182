"""benchmarks/guidance_overhead.py runs for every TAG type and writes the JSON its numbers are quoted from
(a smoke run: two calls per case, so its timings mean nothing)."""

import json
import os
import subprocess
import sys
from pathlib import Path

from lerobot_tag import registry

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "guidance_overhead.py"


def test_the_benchmark_reports_every_case_for_every_policy_type():
    args = [
        sys.executable,
        str(SCRIPT),
        "--policy",
        "all",
        "--repeats",
        "2",
        "--rounds",
        "2",
        "--warmup",
        "0",
        "--chunk-size",
        "4",
        "--schedules",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    result = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    rows = [json.loads(line) for line in result.stdout.splitlines() if line.startswith("{")]
    assert [r["policy_type"] for r in rows] == list(registry.BUILTIN)
    for r in rows:
        assert r["chunk_size"] == 4 and r["machine"]["torch_threads"] >= 1 and "load_avg_1min" in r["machine"]
        assert set(r["results"]) == {
            "plain (w = 1)",
            "TAG background, cached",
            "TAG black, cached",
            "TAG background, first call",
            "TAG erase (per-frame embed)",
            "TAG background, first half",
            "naive two-pass TAG",
            "TAG background, second half",
            "TAG background, middle",
        }
        assert r["results"]["plain (w = 1)"]["ratio_vs_plain"] == 1.0
        assert all(v["n"] == 2 and v["median_ms"] > 0 for v in r["results"].values())
