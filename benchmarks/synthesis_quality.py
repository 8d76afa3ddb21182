"""Synthesis quality against exact counterfactuals.

Input: any LeRobotDataset whose cameras have exact ``_erased`` and ``_target_mask`` streams, e.g. one
recorded from the MuJoCo env with the streams as features
(``lerobot-tag-record --env.task=pick_place --stream_storage=image --root=data/tag_pp``), or
``--toy=true`` for a drawn one.

1. Inpainting backends given the true masks (dilated like the pipeline does): PSNR and SSIM of the
   inpainted frames against the exact erased frames, inside the true mask and outside it; frames/s.
2. The full pipeline, when ``--models.detector``, ``--models.tracker`` and ``--models.vlm`` are given
   (local paths to real weights): mask IoU against the true mask, then the same image scores, and
   frames/s per stage. With tiny random models (``lerobot_tag.synthesis.tiny_models``) the scores are
   meaningless; the benchmark says so and does not report them.

    python benchmarks/synthesis_quality.py --dataset.root=data/tag_pp --dataset.repo_id=local/tag_pp
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import draccus
import numpy as np

from lerobot_tag import naming
from lerobot_tag.datasets import episode_io
from lerobot_tag.synthesis import masks as mask_ops
from lerobot_tag.synthesis.inpaint import available_backends, make_inpainter, minimax_remover_available
from lerobot_tag.synthesis.metrics import mask_iou, region_scores


@dataclass
class BenchDataset:
    repo_id: str = "local/bench"
    root: str | None = None
    episodes: list[int] | None = None  # default: the first max_episodes


@dataclass
class BenchModels:
    vlm: str = ""
    detector: str = ""
    tracker: str = ""


@dataclass
class BenchConfig:
    dataset: BenchDataset = field(default_factory=BenchDataset)
    models: BenchModels = field(default_factory=BenchModels)
    toy: bool = False  # benchmark a drawn toy dataset instead of --dataset
    cameras: str = ""  # default: every camera with _erased and _target_mask streams
    backends: str = "none,telea,ns,gray_mask,black_mask"  # add minimax_remover if installed
    max_episodes: int = 4
    toy_frames: int = 12  # frames per episode of the --toy dataset
    dilation_kernel: int = 5
    inpaint_radius: int = 3
    minimax_weights: str = ""
    max_boxes: int = 0  # full pipeline: track at most this many boxes (0: all)
    verify: bool = True  # full pipeline: run the VLM verifier (else every attempt is accepted)
    device: str = "auto"
    json_out: str | None = None


def _json_safe(x):
    if isinstance(x, float) and (math.isinf(x) or math.isnan(x)):
        return None if math.isnan(x) else "inf"
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json_safe(v) for v in x]
    return x


def load_reference(cfg: BenchConfig):
    """(dataset, [(episode, camera, task, frames, erased, true_mask)])."""
    if cfg.toy:
        from lerobot_tag.synthesis.toy_dataset import write_toy_dataset

        root = Path(tempfile.mkdtemp(prefix="tag_toy_")) / "toy"
        write_toy_dataset(
            root,
            repo_id="local/toy_bench",
            num_episodes=cfg.max_episodes,
            num_frames=cfg.toy_frames,
            height=96,
            width=96,
        )
        cfg.dataset.root, cfg.dataset.repo_id = str(root), "local/toy_bench"
    if not cfg.dataset.root:
        sys.exit("Give --dataset.root (a LeRobotDataset with _erased/_target_mask streams) or --toy=true.")
    ds = episode_io.open_source(cfg.dataset.repo_id, cfg.dataset.root)
    cams = [naming.camera_key(c) for c in cfg.cameras.split(",") if c.strip()] or [
        c
        for c in naming.model_camera_keys(ds.meta.camera_keys)
        if naming.erased_key(c) in ds.meta.features and naming.target_mask_key(c) in ds.meta.features
    ]
    missing = [
        c
        for c in cams
        if naming.erased_key(c) not in ds.meta.features or naming.target_mask_key(c) not in ds.meta.features
    ]
    if not cams or missing:
        sys.exit(
            f"{cfg.dataset.root}: cameras {missing or '(none)'} lack exact _erased/_target_mask streams; "
            "record the dataset with lerobot-tag-record --stream_storage=image (counterfactual streams as "
            "features) or use --toy=true."
        )
    episodes = cfg.dataset.episodes or list(range(min(cfg.max_episodes, ds.meta.total_episodes)))
    samples = []
    for ep in episodes:
        items = episode_io.read_episode(ds, ep)
        for cam in cams:
            frames = episode_io.camera_frames(items, cam)
            erased = episode_io.camera_frames(items, naming.erased_key(cam))
            mask = np.stack(
                [
                    mask_ops.from_mask_image(episode_io.to_uint8_hwc(it[naming.target_mask_key(cam)]))
                    for it in items
                ]
            )
            samples.append((ep, cam, items[0]["task"], frames, erased, mask))
    return ds, samples


def pooled(rows: list[dict]) -> dict:
    """Frame-weighted mean of per-episode scores (inf PSNR kept as inf)."""
    keys = [k for k in rows[0] if k.startswith(("psnr", "ssim", "iou"))]
    out = {}
    for k in keys:
        vals = [(r[k], r["frames"]) for r in rows if r.get(k) is not None]
        if not vals:
            out[k] = None
        elif any(math.isinf(v) for v, _ in vals):
            out[k] = float("inf") if all(math.isinf(v) for v, _ in vals) else None
        else:
            out[k] = sum(v * n for v, n in vals) / sum(n for _, n in vals)
    return out


def bench_backends(cfg: BenchConfig, samples) -> list[dict]:
    rows = []
    for name in [b.strip() for b in cfg.backends.split(",") if b.strip()]:
        if name == "minimax_remover" and not minimax_remover_available():
            rows.append({"backend": name, "skipped": "not installed (optional external install)"})
            continue
        if name != "none" and name not in available_backends():
            sys.exit(f"unknown backend {name!r}; choose from {['none', *available_backends()]}")
        inpainter = (
            None
            if name == "none"
            else make_inpainter(
                name, radius=cfg.inpaint_radius, minimax_weights=cfg.minimax_weights, device=cfg.device
            )
        )
        per_ep, seconds, frames_done = [], 0.0, 0
        for ep, cam, _task, frames, erased, mask in samples:
            m = mask_ops.dilate(mask, cfg.dilation_kernel)
            t0 = time.perf_counter()
            out = frames if inpainter is None else inpainter.inpaint(frames, m)
            seconds += time.perf_counter() - t0
            frames_done += len(frames)
            per_ep.append(
                {"episode": ep, "camera": cam, "frames": len(frames), **region_scores(out, erased, mask)}
            )
        cams = sorted({r["camera"] for r in per_ep})
        by_camera = {naming.camera_name(c): pooled([r for r in per_ep if r["camera"] == c]) for c in cams}
        rows.append(
            {
                "backend": name,
                **pooled(per_ep),
                "fps": frames_done / seconds if seconds > 0 and inpainter is not None else None,
                "by_camera": by_camera if len(cams) > 1 else {},
                "episodes": per_ep,
            }
        )
    return rows


def bench_pipeline(cfg: BenchConfig, samples) -> dict | None:
    m = cfg.models
    if not (m.detector and m.tracker and m.vlm):
        return None
    from lerobot_tag.synthesis.config import DatasetSpec, OutputSpec, SynthesizeConfig
    from lerobot_tag.synthesis.parse import InstructionCache
    from lerobot_tag.synthesis.runner import build_synthesizer
    from lerobot_tag.synthesis.tiny_models import is_tiny_random

    random_models = [p for p in (m.vlm, m.detector, m.tracker) if Path(p).exists() and is_tiny_random(p)]
    scfg = SynthesizeConfig(
        dataset=DatasetSpec(repo_id="bench"),
        output=OutputSpec(root="/nonexistent/bench"),
        device=cfg.device,
        streams="erased",
        dilation_kernel=cfg.dilation_kernel,
    )
    scfg.models.vlm, scfg.models.detector, scfg.models.tracker = m.vlm, m.detector, m.tracker
    scfg.inpaint.radius, scfg.verify.enabled = cfg.inpaint_radius, cfg.verify
    scfg.detection.max_boxes = cfg.max_boxes
    synth = build_synthesizer(scfg, InstructionCache(None))
    per_ep = []
    for ep, cam, task, frames, erased, mask in samples:
        res = synth.run_episode(ep, task, {cam: frames}, streams=("erased",))
        row = {
            "episode": ep,
            "camera": cam,
            "frames": len(frames),
            "kept": res.report.kept,
            "attempts": len(res.report.streams[0].attempts) if res.report.streams else 0,
            "target_description": res.report.target_description,
        }
        if res.report.kept:
            row["iou"] = mask_iou(res.masks[cam], mask)
            row.update(region_scores(res.erased[cam], erased, mask))
        per_ep.append(row)
    kept = [r for r in per_ep if r["kept"]]
    out = {
        "models": {"vlm": m.vlm, "detector": m.detector, "tracker": m.tracker},
        "kept": len(kept),
        "episodes_total": len(per_ep),
        "stage_fps": synth.stage_fps(),
    }
    if random_models:
        out["meaningless"] = (
            f"random-weight tiny models ({random_models}): detection, mask IoU and image "
            "scores of the full pipeline are meaningless and are not reported"
        )
        out["episodes"] = [
            {k: v for k, v in r.items() if k in ("episode", "camera", "frames", "kept", "attempts")}
            for r in per_ep
        ]
    else:
        out.update(pooled(kept) if kept else {})
        out["episodes"] = per_ep
    return out


def fmt(x, digits=2):
    if x is None:
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return f"{x:.{digits}f}" if isinstance(x, float) else str(x)


def print_tables(result: dict) -> None:
    print(
        f"\nDataset: {result['dataset']}  ({result['samples']} episode-cameras, {result['frames']} frames, "
        f"true masks dilated {result['dilation_kernel']}x{result['dilation_kernel']})"
    )
    print(
        "\nInpainting given the true masks (vs exact erased frames; frame-weighted means of per-episode scores)"
    )
    print(f"| {'backend':<16} | PSNR in | SSIM in | PSNR out | SSIM out | frames/s |")
    print(f"|{'-' * 18}|---------|---------|----------|----------|----------|")
    for r in result["backends"]:
        if "skipped" in r:
            print(f"| {r['backend']:<16} | skipped: {r['skipped']}")
            continue
        print(
            f"| {r['backend']:<16} | {fmt(r['psnr_inside']):>7} | {fmt(r['ssim_inside'], 3):>7} | "
            f"{fmt(r['psnr_outside']):>8} | {fmt(r['ssim_outside'], 3):>8} | {fmt(r['fps'], 0):>8} |"
        )
        for cam, c in r["by_camera"].items():
            label = f"  [{cam}]"
            print(
                f"| {label:<16} | {fmt(c['psnr_inside']):>7} | {fmt(c['ssim_inside'], 3):>7} | "
                f"{fmt(c['psnr_outside']):>8} | {fmt(c['ssim_outside'], 3):>8} | {'':>8} |"
            )
    p = result.get("pipeline")
    if p is None:
        print(
            "\nFull pipeline: not run (give --models.vlm, --models.detector and --models.tracker as local paths)."
        )
        return
    print("\nFull pipeline (parse -> detect -> track -> inpaint(telea) -> verify)")
    print(
        "stage throughput (frames/s; parse: sampled frames, verify: checks/s): "
        + ", ".join(f"{k} {v:.1f}" for k, v in p["stage_fps"].items())
    )
    if "meaningless" in p:
        print(f"WARNING: {p['meaningless']}. Only the code path and its timing were exercised.")
        return
    print(
        f"kept {p['kept']}/{p['episodes_total']}  mask IoU {fmt(p.get('iou'), 3)}  PSNR in {fmt(p.get('psnr_inside'))}"
        f"  SSIM in {fmt(p.get('ssim_inside'), 3)}  PSNR out {fmt(p.get('psnr_outside'))}"
        f"  SSIM out {fmt(p.get('ssim_outside'), 3)}"
    )


def main(cfg: BenchConfig) -> dict:
    _, samples = load_reference(cfg)
    result = {
        "dataset": cfg.dataset.root,
        "samples": len(samples),
        "frames": sum(len(s[3]) for s in samples),
        "dilation_kernel": cfg.dilation_kernel,
        "backends": bench_backends(cfg, samples),
        "pipeline": bench_pipeline(cfg, samples),
    }
    print_tables(result)
    safe = _json_safe(result)
    print("\nJSON:\n" + json.dumps({k: v for k, v in safe.items()}, indent=None)[:100000])
    if cfg.json_out:
        Path(cfg.json_out).write_text(json.dumps(safe, indent=2))
    return result


if __name__ == "__main__":
    main(draccus.parse(BenchConfig))
