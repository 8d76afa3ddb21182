"""Synthesis quality against exact counterfactuals: the ``_erased`` and the ``_background`` stream.

Input: a LeRobotDataset whose cameras carry exact ``_erased`` and ``_target_mask`` streams (and, for the
background, ``_background``) as features. Without ``--dataset.root`` the benchmark records its own with
``lerobot-tag-record``'s ``record()`` (the recipe of docs/synthesis.md: 8 pick_place episodes, 96x96, front
and wrist, streams as PNG features) into ``outputs/synthesis_quality/`` and reuses it on reruns;
``--toy=true`` draws a small one instead.

1. Inpainting backends given the true masks, dilated 5x5 like the pipeline:
   - ``_erased``: every frame, the target mask inpainted, scored against the exact target-erased render;
   - ``_background``: frame 0 of each episode and camera (the frame the pipeline inpaints), every movable
     object and the robot inpainted, scored against the exact background render. Their true mask is where
     the exact erased frame 0 differs from the exact background, plus the target mask: the renders are
     noise-free and hide geoms exactly, so that is precisely what the background removes.
   PSNR and SSIM inside the undilated true mask and outside it, and images per second.
2. The full pipeline (erased stream), when ``--models.detector``, ``--models.tracker`` and ``--models.vlm``
   are given (local paths to real weights): mask IoU against the true mask, the same image scores, and
   frames/s per stage. With tiny random models (``lerobot_tag.synthesis.tiny_models``) the scores are
   meaningless; the benchmark says so and does not report them.

The default run writes ``benchmarks/results/synthesis_quality.json`` (with its provenance: commit, versions,
CPU, load average, the recipe); ``--write_docs=true`` then regenerates the table in docs/synthesis.md from
that JSON, and ``--from_json=benchmarks/results/synthesis_quality.json --write_docs=true`` does so without
running anything::

    python benchmarks/synthesis_quality.py --write_docs=true
    python benchmarks/synthesis_quality.py --dataset.root=data/tag_pp --dataset.repo_id=local/tag_pp
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import draccus
import numpy as np

from lerobot_tag import naming
from lerobot_tag.datasets import episode_io
from lerobot_tag.reporting.provenance import cpu_model, git_state
from lerobot_tag.synthesis import masks as mask_ops
from lerobot_tag.synthesis.inpaint import available_backends, make_inpainter, minimax_remover_available
from lerobot_tag.synthesis.metrics import mask_iou, region_scores

REPO = Path(__file__).resolve().parents[1]
DEFAULT_JSON = REPO / "benchmarks" / "results" / "synthesis_quality.json"
DOCS = REPO / "docs" / "synthesis.md"
DOC_BEGIN = "<!-- synthesis_quality:begin"
DOC_END = "<!-- synthesis_quality:end -->"
STREAMS = ("erased", "background")
PACKAGES = ("lerobot", "torch", "numpy", "opencv-python-headless", "opencv-python", "mujoco", "draccus")


@dataclass
class BenchDataset:
    repo_id: str = "local/bench"
    root: str | None = None  # default: record the recipe below (cached) and use that
    episodes: list[int] | None = None  # default: the first max_episodes


@dataclass
class BenchModels:
    vlm: str = ""
    detector: str = ""
    tracker: str = ""


@dataclass
class RecordRecipe:
    """The dataset recorded when no --dataset.root is given (docs/synthesis.md's recipe), cached and reused."""

    task: str = "pick_place"
    episodes: int = 8
    image_size: int = 96
    seed: int = 0
    cache_dir: str = "outputs/synthesis_quality"

    @property
    def name(self) -> str:
        return f"tag_clutter_{self.task}_{self.episodes}ep_{self.image_size}px_seed{self.seed}"

    @property
    def root(self) -> Path:
        return Path(self.cache_dir) / self.name

    def command(self) -> str:
        """The same recording as a ``lerobot-tag-record`` command line."""
        return (
            f"lerobot-tag-record --env.task={self.task} --env.image_size={self.image_size} --stream_storage=image "
            f"--num_episodes={self.episodes} --seed={self.seed} --root={self.root} --repo_id=local/{self.name}"
        )


@dataclass
class BenchConfig:
    dataset: BenchDataset = field(default_factory=BenchDataset)
    models: BenchModels = field(default_factory=BenchModels)
    record: RecordRecipe = field(default_factory=RecordRecipe)
    toy: bool = False  # benchmark a drawn toy dataset instead of --dataset
    cameras: str = ""  # default: every camera with _erased and _target_mask streams
    backends: str = "none,telea,ns,gray_mask,black_mask"  # add minimax_remover if installed
    max_episodes: int = 8
    toy_frames: int = 12  # frames per episode of the --toy dataset
    dilation_kernel: int = 5
    inpaint_radius: int = 3
    minimax_weights: str = ""
    max_boxes: int = 0  # full pipeline: track at most this many boxes (0: all)
    verify: bool = True  # full pipeline: run the VLM verifier (else every attempt is accepted)
    device: str = "auto"
    # Where the JSON goes. Default: benchmarks/results/synthesis_quality.json for a run of the default recipe,
    # nowhere for any other input (so a test or a toy run never overwrites the committed results).
    json_out: str | None = None
    write_docs: bool = False  # regenerate the table in docs/synthesis.md from the JSON
    from_json: str | None = None  # with write_docs: take this JSON instead of running
    docs: str = str(DOCS)


@dataclass
class Sample:
    """One episode of one camera, with its exact streams."""

    episode: int
    camera: str
    task: str
    frames: np.ndarray  # (T, H, W, 3), as the dataset decodes the camera
    erased: np.ndarray  # exact
    mask: np.ndarray  # bool (T, H, W), exact target mask
    background: np.ndarray | None = None  # exact (H, W, 3)
    movable: np.ndarray | None = None  # bool (H, W): what the background removes, on frame 0


def _json_safe(x):
    if isinstance(x, float) and (math.isinf(x) or math.isnan(x)):
        return None if math.isnan(x) else "inf"
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json_safe(v) for v in x]
    return x


# -- provenance ------------------------------------------------------------------------------------------
def provenance() -> dict:
    """What produced the numbers; the load average says whether the frames/s come from a quiet machine."""
    import cv2

    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            pass
    return {
        **git_state(REPO),
        "versions": versions,
        "cpu": cpu_model(),
        "cores_available": len(os.sched_getaffinity(0)),
        "opencv_threads": cv2.getNumThreads(),
        "load_average_start": [round(x, 2) for x in os.getloadavg()],
        "started_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "argv": sys.argv[1:],
    }


# -- reference data --------------------------------------------------------------------------------------
def _recipe_file(recipe: RecordRecipe) -> Path:
    return recipe.root.with_name(recipe.root.name + ".recipe.json")


def record_reference(recipe: RecordRecipe) -> Path:
    """The recipe's dataset, recorded once (resumed if a run was cut off) and reused afterwards."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("SVT_LOG", "1")
    root, done = recipe.root, _recipe_file(recipe)
    if done.is_file() and (root / "meta" / "info.json").is_file():
        return root
    from lerobot_tag.envs.configs import TagClutterEnvConfig
    from lerobot_tag.envs.record import RecordConfig, record

    resume = (root / "meta" / "info.json").is_file()
    print(f"recording the benchmark's dataset ({recipe.command()})" + (" [resuming]" if resume else ""))
    t0 = time.perf_counter()
    ds = record(
        RecordConfig(
            env=TagClutterEnvConfig(task=recipe.task, image_size=recipe.image_size),
            root=str(root),
            repo_id=f"local/{recipe.name}",
            num_episodes=recipe.episodes,
            seed=recipe.seed,
            stream_storage="image",
            resume=resume,
            overwrite=root.exists() and not resume,
        )
    )
    if ds.meta.total_episodes < recipe.episodes:
        sys.exit(f"the expert recorded only {ds.meta.total_episodes} of {recipe.episodes} episodes; rerun to resume.")
    done.write_text(
        json.dumps(
            {
                **asdict(recipe),
                "command": recipe.command(),
                **git_state(REPO),
                "record_seconds": round(time.perf_counter() - t0, 1),
            },
            indent=2,
        )
    )
    return root


def load_reference(cfg: BenchConfig) -> tuple[object, list[Sample], dict]:
    """(dataset, samples, where the data came from)."""
    source: dict = {}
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
            with_background=True,
        )
        cfg.dataset.root, cfg.dataset.repo_id = str(root), "local/toy_bench"
        source = {"kind": "toy", "episodes": cfg.max_episodes, "frames_per_episode": cfg.toy_frames}
    elif not cfg.dataset.root:
        cfg.dataset.root, cfg.dataset.repo_id = str(record_reference(cfg.record)), f"local/{cfg.record.name}"
        source = {
            "kind": "recorded",
            "recipe": {**asdict(cfg.record), "command": cfg.record.command()},
            "recorded": json.loads(_recipe_file(cfg.record).read_text()),
        }
    else:
        source = {"kind": "given", "root": cfg.dataset.root}
    ds = episode_io.open_source(cfg.dataset.repo_id, cfg.dataset.root)
    feats = ds.meta.features
    cams = [naming.camera_key(c) for c in cfg.cameras.split(",") if c.strip()] or [
        c
        for c in naming.model_camera_keys(ds.meta.camera_keys)
        if naming.erased_key(c) in feats and naming.target_mask_key(c) in feats
    ]
    missing = [c for c in cams if naming.erased_key(c) not in feats or naming.target_mask_key(c) not in feats]
    if not cams or missing:
        sys.exit(
            f"{cfg.dataset.root}: cameras {missing or '(none)'} lack exact _erased/_target_mask streams; "
            "record the dataset with lerobot-tag-record --stream_storage=image (counterfactual streams as "
            "features), or leave out --dataset.root to let the benchmark record its own."
        )
    episodes = cfg.dataset.episodes or list(range(min(cfg.max_episodes, ds.meta.total_episodes)))
    samples = []
    for ep in episodes:
        items = episode_io.read_episode(ds, ep)
        for cam in cams:
            frames = episode_io.camera_frames(items, cam)
            erased = episode_io.camera_frames(items, naming.erased_key(cam))
            mask = np.stack(
                [mask_ops.from_mask_image(episode_io.to_uint8_hwc(it[naming.target_mask_key(cam)])) for it in items]
            )
            s = Sample(ep, cam, items[0]["task"], frames, erased, mask)
            if naming.background_key(cam) in feats:
                s.background = episode_io.to_uint8_hwc(items[0][naming.background_key(cam)])
                s.movable = (erased[0] != s.background).any(axis=-1) | mask[0]
            samples.append(s)
    source["cameras"] = [naming.camera_name(c) for c in cams]
    return ds, samples, source


# -- scoring ---------------------------------------------------------------------------------------------
def pooled(rows: list[dict]) -> dict:
    """Frame-weighted mean of per-episode scores (inf PSNR kept as inf)."""
    keys = [k for k in rows[0] if k.startswith(("psnr", "ssim", "iou", "mask_area"))]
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


def stream_case(s: Sample, stream: str):
    """(input frames, true mask, exact reference) of one sample's stream, as the pipeline would inpaint it."""
    if stream == "erased":
        return s.frames, s.mask, s.erased
    return s.frames[:1], s.movable[None], s.background[None]


def _inpainter(cfg: BenchConfig, name: str):
    if name == "none":
        return None
    if name not in available_backends():
        sys.exit(f"unknown backend {name!r}; choose from {['none', *available_backends()]}")
    return make_inpainter(name, radius=cfg.inpaint_radius, minimax_weights=cfg.minimax_weights, device=cfg.device)


def bench_backends(cfg: BenchConfig, samples: list[Sample], stream: str = "erased") -> list[dict]:
    usable = [s for s in samples if stream == "erased" or s.background is not None]
    if not usable:
        return [{"skipped": f"no exact _{stream} stream in the dataset"}]
    rows = []
    for name in [b.strip() for b in cfg.backends.split(",") if b.strip()]:
        if name == "minimax_remover" and not minimax_remover_available():
            rows.append({"backend": name, "skipped": "not installed (optional external install)"})
            continue
        inpainter = _inpainter(cfg, name)
        per_ep, seconds, frames_done = [], 0.0, 0
        for s in usable:
            frames, mask, ref = stream_case(s, stream)
            m = mask_ops.dilate(mask, cfg.dilation_kernel)
            t0 = time.perf_counter()
            out = frames if inpainter is None else inpainter.inpaint(frames, m)
            seconds += time.perf_counter() - t0
            frames_done += len(frames)
            per_ep.append(
                {
                    "episode": s.episode,
                    "camera": s.camera,
                    "frames": len(frames),
                    "mask_area": float(mask.mean()),
                    **region_scores(out, ref, mask),
                }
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


def bench_pipeline(cfg: BenchConfig, samples: list[Sample]) -> dict | None:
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
    for s in samples:
        res = synth.run_episode(s.episode, s.task, {s.camera: s.frames}, streams=("erased",))
        row = {
            "episode": s.episode,
            "camera": s.camera,
            "frames": len(s.frames),
            "kept": res.report.kept,
            "attempts": len(res.report.streams[0].attempts) if res.report.streams else 0,
            "target_description": res.report.target_description,
        }
        if res.report.kept:
            row["iou"] = mask_iou(res.masks[s.camera], s.mask)
            row.update(region_scores(res.erased[s.camera], s.erased, s.mask))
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
            {k: v for k, v in r.items() if k in ("episode", "camera", "frames", "kept", "attempts")} for r in per_ep
        ]
    else:
        out.update(pooled(kept) if kept else {})
        out["episodes"] = per_ep
    return out


# -- output ----------------------------------------------------------------------------------------------
def fmt(x, digits=2):
    if x is None:
        return "-"
    if x == "inf" or (isinstance(x, float) and math.isinf(x)):
        return "inf"
    return f"{x:.{digits}f}" if isinstance(x, float) else str(x)


STREAM_TITLES = {
    "erased": "`_erased`: every frame, the target inpainted, against the exact target-erased render",
    "background": "`_background`: frame 0 of each episode and camera, every movable object and the robot "
    "inpainted, against the exact background render",
}


def table_lines(rows: list[dict], rate: str) -> list[str]:
    """A markdown table of one stream's backends, per-camera rows under each (as printed and as in the docs)."""
    lines = [f"| backend | PSNR in | SSIM in | PSNR out | SSIM out | {rate} |", "|---|---|---|---|---|---|"]
    for r in rows:
        if "skipped" in r:
            lines.append(f"| {r.get('backend', '-')} | skipped: {r['skipped']} | | | | |")
            continue
        label = "none (source frame)" if r["backend"] == "none" else r["backend"]
        lines.append(
            f"| {label} | {fmt(r['psnr_inside'])} | {fmt(r['ssim_inside'], 3)} | {fmt(r['psnr_outside'])} "
            f"| {fmt(r['ssim_outside'], 3)} | {fmt(r['fps'], 0)} |"
        )
        for cam, c in r["by_camera"].items():
            lines.append(
                f"| &nbsp;&nbsp;{cam} | {fmt(c['psnr_inside'])} | {fmt(c['ssim_inside'], 3)} | "
                f"{fmt(c['psnr_outside'])} | {fmt(c['ssim_outside'], 3)} | |"
            )
    return lines


def print_tables(result: dict) -> None:
    print(
        f"\nDataset: {result['dataset']}  ({result['samples']} episode-cameras, {result['frames']} frames, "
        f"true masks dilated {result['dilation_kernel']}x{result['dilation_kernel']}); frame-weighted means of "
        "per-episode scores, inside / outside the undilated true mask"
    )
    for stream in STREAMS:
        print(f"\n{STREAM_TITLES[stream]}")
        print("\n".join(table_lines(result["streams"][stream], "frames/s" if stream == "erased" else "images/s")))
    p = result.get("pipeline")
    if p is None:
        print("\nFull pipeline: not run (give --models.vlm, --models.detector and --models.tracker as local paths).")
        return
    print("\nFull pipeline (parse -> detect -> track -> inpaint(telea) -> verify), erased stream")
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


def docs_section(result: dict) -> str:
    """The generated part of docs/synthesis.md: the setting, both tables and where they came from."""
    prov, src = result["provenance"], result["source"]
    recipe = src.get("recipe", {})
    load = prov["load_average_start"][0]
    quiet = (
        f"load average {load:.2f} at the start, a quiet machine"
        if load < 0.5
        else f"load average {load:.2f} at the start (other jobs were running): the images/s are not "
        "quiet-machine figures; PSNR and SSIM do not depend on load"
    )
    what = f"`{result['dataset']}`"
    if recipe:
        size = f"{recipe['image_size']}x{recipe['image_size']}"
        what = (
            f"{recipe['episodes']} `{recipe['task']}` episodes recorded by the benchmark ({size}, seed "
            f"{recipe['seed']}: `{recipe['command']}`)"
        )
    erased_frames = result["frames"]
    bg_images = sum(len(r["episodes"]) for r in result["streams"]["background"][:1] if "episodes" in r)
    lines = [
        f"{DOC_BEGIN} generated by `python benchmarks/synthesis_quality.py --write_docs=true` from "
        f"benchmarks/results/synthesis_quality.json; do not edit by hand -->",
        f"Measured on {what}; cameras {', '.join(src['cameras'])}: {erased_frames} erased frames and {bg_images} "
        f"background images; true masks dilated {result['dilation_kernel']}x{result['dilation_kernel']}, "
        f"OpenCV radius {result['inpaint_radius']}; scores are frame-weighted means of per-episode scores, inside "
        f"and outside the undilated true mask. Commit `{(prov['commit'] or 'unknown')[:10]}`"
        f"{' (uncommitted changes)' if prov.get('dirty') else ''}, {prov['cpu']}, "
        f"{prov['cores_available']} cores, {quiet}.",
        "",
    ]
    for stream in STREAMS:
        lines += [
            f"{STREAM_TITLES[stream]}:",
            "",
            *table_lines(result["streams"][stream], "frames/s" if stream == "erased" else "images/s"),
            "",
        ]
    lines.append(DOC_END)
    return "\n".join(lines)


def write_docs(result: dict, path: str | Path) -> None:
    """Replace the generated section of ``path`` (between the markers) with ``docs_section(result)``."""
    path = Path(path)
    text = path.read_text()
    start, end = text.find(DOC_BEGIN), text.find(DOC_END)
    if start < 0 or end < start:
        sys.exit(f"{path} has no '{DOC_BEGIN} ... {DOC_END}' section to regenerate.")
    path.write_text(text[:start] + docs_section(result) + text[end + len(DOC_END) :])
    print(f"wrote the table of {path} from the JSON")


def default_json(cfg: BenchConfig, source: dict) -> Path | None:
    """Only the default recipe writes the committed results file."""
    if cfg.json_out:
        return Path(cfg.json_out)
    default = source.get("kind") == "recorded" and asdict(cfg.record) == asdict(RecordRecipe())
    return DEFAULT_JSON if default and not cfg.dataset.episodes and cfg.max_episodes >= cfg.record.episodes else None


def main(cfg: BenchConfig) -> dict:
    if cfg.from_json:
        result = json.loads(Path(cfg.from_json).read_text())
        if cfg.write_docs:
            write_docs(result, cfg.docs)
        return result
    prov = provenance()
    _, samples, source = load_reference(cfg)
    result = {
        "provenance": prov,
        "source": source,
        "dataset": cfg.dataset.root,
        "samples": len(samples),
        "frames": sum(len(s.frames) for s in samples),
        "dilation_kernel": cfg.dilation_kernel,
        "inpaint_radius": cfg.inpaint_radius,
        "streams": {stream: bench_backends(cfg, samples, stream) for stream in STREAMS},
        "pipeline": bench_pipeline(cfg, samples),
    }
    prov["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    print_tables(result)
    safe = _json_safe(result)
    out = default_json(cfg, source)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(safe, indent=2) + "\n")
        print(f"\nwrote {out}")
    if cfg.write_docs:
        if out is None:
            sys.exit("--write_docs=true takes the default recipe's results (or --from_json=...); this run wrote none.")
        write_docs(safe, cfg.docs)
    return safe


if __name__ == "__main__":
    if "-h" in sys.argv[1:] or "--help" in sys.argv[1:]:
        from lerobot_tag.synthesis.cli_help import format_help

        print(
            format_help(
                BenchConfig, "benchmarks/synthesis_quality.py", sys.argv[1:], description=__doc__.split("\n\n")[0]
            )
        )
        sys.exit(0)
    main(draccus.parse(BenchConfig))
