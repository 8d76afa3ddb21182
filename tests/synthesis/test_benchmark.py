"""benchmarks/synthesis_quality.py on a drawn dataset with exact streams, and on tiny random models."""

import importlib.util
import json
import sys
from pathlib import Path

import draccus

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "synthesis_quality.py"


def load_bench():
    spec = importlib.util.spec_from_file_location("synthesis_quality", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses resolve string annotations through sys.modules
    spec.loader.exec_module(mod)
    return mod


def test_backends_scored_against_exact_erased_frames(tmp_path, capsys):
    bench = load_bench()
    out = tmp_path / "bench.json"
    cfg = draccus.parse(
        bench.BenchConfig, args=["--toy=true", "--max_episodes=2", "--toy_frames=3", f"--json_out={out}"]
    )
    bench.main(cfg)
    text = capsys.readouterr().out
    assert "| telea" in text and "Full pipeline: not run" in text
    rows = {r["backend"]: r for r in json.loads(out.read_text())["backends"]}
    # the drawn erased frames differ from the source only inside the target mask
    assert rows["none"]["psnr_outside"] == "inf"
    assert rows["telea"]["psnr_inside"] > rows["none"]["psnr_inside"]
    assert rows["black_mask"]["ssim_inside"] < rows["telea"]["ssim_inside"]
    assert rows["telea"]["fps"] > 0


def test_tiny_random_models_are_flagged_meaningless(tiny_dirs, tmp_path, capsys):
    bench = load_bench()
    out = tmp_path / "bench.json"
    cfg = draccus.parse(
        bench.BenchConfig,
        args=[
            "--toy=true",
            "--max_episodes=1",
            "--toy_frames=3",
            "--backends=telea",
            "--verify=false",
            "--max_boxes=2",
            f"--models.vlm={tiny_dirs['vlm']}",
            f"--models.detector={tiny_dirs['detector']}",
            f"--models.tracker={tiny_dirs['tracker']}",
            "--device=cpu",
            f"--json_out={out}",
        ],
    )
    bench.main(cfg)
    text = capsys.readouterr().out
    assert "WARNING: random-weight tiny models" in text and "are meaningless" in text
    assert not any(line.startswith("kept ") for line in text.splitlines())  # no score line
    pipe = json.loads(out.read_text())["pipeline"]
    assert "meaningless" in pipe and "iou" not in pipe
    assert all("iou" not in e and "psnr_inside" not in e for e in pipe["episodes"])
    assert set(pipe["stage_fps"]) >= {"parse", "detect"}
