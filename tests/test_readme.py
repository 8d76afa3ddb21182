"""The README's usage block, run as written: extracted from README.md, scaled down only by flags
appended to each command (later flags win in LeRobot's parser and in argparse), in a fresh folder."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# Appended to the commands that start with these words: episodes, steps and rollouts cut to a minimum.
SCALE = {
    "lerobot-tag-record": "--num_episodes=2",
    "lerobot-train": "--steps=2 --save_freq=2 --batch_size=4 --log_freq=1 --num_workers=0",
    "lerobot-eval": "--eval.n_episodes=1 --eval.batch_size=1 --env.episode_length=4",
    "python -m lerobot_tag.experiment.sensitivity": "--episodes=1 --scales 1.25 --modes background",
}


def usage_block() -> list[str]:
    """The commands of the first bash block under ``## Usage``, continuation lines joined."""
    text = (REPO / "README.md").read_text()
    section = text[text.index("## Usage\n") :]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    lines = [re.sub(r"\s+#.*$", "", c).strip() for c in block.replace("\\\n", " ").splitlines()]  # comments
    return [c for c in lines if c and not c.startswith("#")]


def scaled(command: str) -> str:
    if command == "source .venv/bin/activate":  # the venv of this checkout, wherever the test runs
        return f"source {Path(sys.executable).parent / 'activate'}"
    for start, flags in SCALE.items():
        if command.startswith(start):
            return f"{command} {flags}"
    return command


def test_the_usage_block_is_what_the_test_runs():
    commands = usage_block()
    starts = [next((s for s in SCALE if c.startswith(s)), None) for c in commands]
    assert starts.count("lerobot-eval") == 4 and {"lerobot-tag-record", "lerobot-train"} <= set(starts)
    assert any("--policy.uncond_mode=erase" in c for c in commands)
    assert any("--policy.background_images=" in c for c in commands)


@pytest.mark.slow
def test_the_readme_usage_block_runs_as_written(tmp_path):
    script = tmp_path / "usage.sh"
    script.write_text("\n".join(["set -euo pipefail", *map(scaled, usage_block())]) + "\n")
    env = {k: v for k, v in os.environ.items() if k != "VIRTUAL_ENV"}
    result = subprocess.run(["bash", str(script)], cwd=tmp_path, capture_output=True, text=True, env=env, timeout=1200)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert "--dataset.repo_id=local/tag_clutter_reach --dataset.root=" in result.stdout  # the recorder's hint
    for name in ("background", "black", "erase", "background_file"):
        info = json.loads((tmp_path / "outputs" / "eval" / name / "eval_info.json").read_text())
        assert info["overall"]["n_episodes"] == 1, name
    assert "| w = 1.25, background |" in result.stdout  # the sensitivity table
