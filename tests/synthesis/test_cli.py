"""One end-to-end run of the real console script with tiny real models: killed with SIGKILL after the
first finished episode, rerun, and checked as a LeRobotDataset."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_tag import naming

from .test_runner import tree_digest

CAM = "observation.images.front"


def cli(args, env):
    exe = Path(sys.executable).with_name("lerobot-tag-synthesize")
    assert exe.exists(), "console script missing: install the package (pip install -e .)"
    return subprocess.Popen([str(exe), *args], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_cli_killed_and_resumed_writes_a_valid_dataset(tiny_dirs, toy_source, tmp_path):
    out, work = tmp_path / "out", tmp_path / "out.work"
    args = [
        "--dataset.repo_id=local/toy_source",
        f"--dataset.root={toy_source}",
        f"--output.root={out}",
        "--output.repo_id=local/toy_tag_cli",
        "--cameras=front",
        "--verify.enabled=false",
        "--parse.max_new_tokens=6",
        "--detection.max_boxes=2",
        f"--models.vlm={tiny_dirs['vlm']}",
        f"--models.detector={tiny_dirs['detector']}",
        f"--models.tracker={tiny_dirs['tracker']}",
        "--device=cpu",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    before = tree_digest(toy_source)

    proc = cli(args, env)
    first = work / "episodes" / "ep_000000.json"
    deadline = time.time() + 180
    while not first.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    log = proc.communicate()[0]
    assert first.exists(), log[-3000:]
    assert not out.exists(), "killed before the end, so no output dataset may exist yet"
    finished = sorted(p.name for p in (work / "episodes").glob("*.json"))
    assert 1 <= len(finished) < 3
    stamp = first.stat().st_mtime_ns

    proc = cli(args, env)
    log = proc.communicate(timeout=300)[0]
    assert proc.returncode == 0, log[-3000:]
    assert first.stat().st_mtime_ns == stamp  # the finished episode was not redone
    assert tree_digest(toy_source) == before

    report = json.loads((out / "synthesis_report.json").read_text())
    assert [r["episode_index"] for r in report["episodes"]] == [0, 1, 2]
    # episodes 0 and 2 share an instruction: the cache written before the kill served episode 2
    assert report["episodes"][2]["description_from_cache"] is True
    assert (work / "instruction_cache.json").exists()
    kept = report["summary"]["kept"]
    ds = LeRobotDataset("local/toy_tag_cli", root=out)
    assert ds.meta.total_episodes == kept
    for r in report["episodes"]:
        stream = r["streams"][0]
        assert stream["stream"] == "erased" and stream["attempts"][0]["threshold"] == 0.35
        assert r["kept"] or r["drop_reason"]
    if kept:
        item = ds[0]
        for key in (naming.erased_key(CAM), naming.target_mask_key(CAM), naming.background_key(CAM)):
            assert item[key].shape == item[CAM].shape
    assert "stage_fps" in report and '"kept"' in log
