"""benchmarks/synthesis_quality.py: both streams scored on a drawn dataset, the no-argument path (records its
own dataset, reused on reruns), the docs table generated from the committed JSON, and tiny random models."""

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
    assert "| telea" in text and "Full pipeline: not run" in text and "`_background`" in text
    streams = json.loads(out.read_text())["streams"]
    for name in ("erased", "background"):
        rows = {r["backend"]: r for r in streams[name]}
        # the drawn erased frames and background differ from the source only inside the true mask
        assert rows["none"]["psnr_outside"] == "inf", name
        assert rows["telea"]["psnr_inside"] > rows["none"]["psnr_inside"], name
        assert rows["black_mask"]["ssim_inside"] < rows["telea"]["ssim_inside"], name
        assert rows["telea"]["fps"] > 0
    assert len(streams["background"][0]["episodes"]) == 2  # one image per episode


def test_no_arguments_records_its_own_dataset_and_scores_both_streams(tmp_path, capsys, monkeypatch):
    """The no-argument path at a tiny scale: one 32x32 pick_place episode recorded, then reused."""
    monkeypatch.setenv("MUJOCO_GL", "egl")
    bench = load_bench()
    args = [
        "--record.episodes=1",
        "--record.image_size=32",
        f"--record.cache_dir={tmp_path / 'cache'}",
        "--backends=none,telea",
    ]
    result = bench.main(draccus.parse(bench.BenchConfig, args=args))
    assert bench.default_json(draccus.parse(bench.BenchConfig, args=args), result["source"]) is None
    assert "recording the benchmark's dataset" in capsys.readouterr().out
    recipe = result["source"]["recipe"]
    assert recipe["episodes"] == 1 and recipe["command"].startswith("lerobot-tag-record --env.task=pick_place")
    assert result["source"]["cameras"] == ["front", "wrist"] and result["samples"] == 2
    for name in ("erased", "background"):
        rows = {r["backend"]: r for r in result["streams"][name]}
        assert rows["telea"]["psnr_inside"] > rows["none"]["psnr_inside"], name
        assert set(rows["telea"]["by_camera"]) == {"front", "wrist"}
    assert {"commit", "versions", "cpu", "load_average_start", "load_average_end"} <= set(result["provenance"])

    stamp = (tmp_path / "cache").stat().st_mtime_ns, sorted(p.name for p in (tmp_path / "cache").iterdir())
    again = bench.main(draccus.parse(bench.BenchConfig, args=args))
    assert "recording" not in capsys.readouterr().out  # the cached dataset was reused
    assert ((tmp_path / "cache").stat().st_mtime_ns, sorted(p.name for p in (tmp_path / "cache").iterdir())) == stamp
    assert again["streams"]["erased"][1]["psnr_inside"] == result["streams"]["erased"][1]["psnr_inside"]


def test_docs_table_is_generated_from_the_committed_json(tmp_path):
    bench = load_bench()
    result = json.loads(bench.DEFAULT_JSON.read_text())
    section = bench.docs_section(result)
    assert section in bench.DOCS.read_text(), "docs/synthesis.md is stale: run --from_json=... --write_docs=true"
    telea = next(r for r in result["streams"]["erased"] if r["backend"] == "telea")
    assert f"| telea | {telea['psnr_inside']:.2f} | {telea['ssim_inside']:.3f} |" in section
    assert result["source"]["recipe"] == {
        **bench.asdict(bench.RecordRecipe()),
        "command": bench.RecordRecipe().command(),
    }

    doc = tmp_path / "doc.md"
    doc.write_text(f"intro\n{bench.DOC_BEGIN} old -->\n| stale |\n{bench.DOC_END}\noutro\n")
    bench.main(
        draccus.parse(
            bench.BenchConfig, args=[f"--from_json={bench.DEFAULT_JSON}", "--write_docs=true", f"--docs={doc}"]
        )
    )
    assert doc.read_text() == f"intro\n{section}\noutro\n"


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
