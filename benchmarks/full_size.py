"""Full-size TAG policies with no network: build time, peak memory, and chunk latency beside its FLOP floor.

    python benchmarks/full_size.py --policy tag_pi0 --dtype float32              # one type and dtype per process
    python benchmarks/full_size.py --policy tag_smolvla --dtype bfloat16 --steps 5 --rounds 3
    python benchmarks/full_size.py --policy tag_pi05 --check                     # correctness, float32, 2 steps
    python benchmarks/full_size.py --policy tag_pi05 --first-step                # PI05Policy -> convert -> tag_pi05
    python benchmarks/full_size.py --policy all --device cuda --dtype bfloat16 --batch-size 1 8
    python benchmarks/full_size.py --size tiny ...                               # the same at the tiny size (dry runs)

Every model is the LeRobot module at its real size with random weights (nothing pretrained can be fetched
offline). What would ask the hub is answered locally, by the options a user gives for an offline build:
tag_pi0 and tag_pi05 tokenize with ``--policy.tokenizer_name=lerobot_tag/offline-paligemma-word-tokenizer``
(a word tokenizer padded to PaliGemma's 257152 ids, lerobot_tag/policies/common/tokenizer.py), tag_smolvla
builds ``--policy.vlm_model_name=lerobot_tag/offline-SmolVLM2-500M-Video-Instruct`` (SmolVLM2-500M's shapes,
tag_smolvla/smolvlm_offline.py). Latency does not depend on which words the token ids stand for.

Timing (the default mode): per batch size, the plain policy (w = 1, LeRobot's chunk bit for bit), TAG with a
cached background, with black, with erase (one more image embedded per call) and the naive two-pass TAG
(the type's ``reference.two_pass_tag``: two prefixes, two expert calls per step), in alternating rounds
(ABCDE ABCDE ...; a ratio is the median over rounds of the case against plain in the same round). Beside
each ratio, its floor from the model's FLOPs (torch's FlopCounterMode, matmul-like ops): with C cameras
embedded at E FLOPs each, a prefix forward of P at batch B and an expert step of D, plain costs
C E + P + N D; guided with a cached uncond image runs the prefix and every expert step at 2B but embeds
only the real cameras (the wrist's embedding is shared, the background's cached), C E + 2 (P + N D), so its
floor is 1 + (P + N D) / (C E + P + N D); erase adds one embedding per guided camera; the two-pass costs 2x.
Where time is proportional to FLOPs (a compute-bound CPU) the measured ratio sits near its floor; a GPU at
batch 1 is bound by reading the weights, which the 2B batch reads once, and can go below it.

The JSON of a run (one type, dtype, device and size per process) goes to ``--out``; it records the build
time, peak RSS (VmHWM, which counts mmap-ed checkpoint pages too) and anonymous RSS, the load average
before and after, the threads, and the FLOP counts. Load compresses the ratios: figures from a run whose
1-minute load was >= 0.5 before it started are flagged (``machine.busy``). ``benchmarks/full_size_table.py``
renders docs/policy.md's table from these files.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import nullcontext
from pathlib import Path

import torch

from lerobot.configs import FeatureType, PolicyFeature

import lerobot_tag
from lerobot_tag import naming, registry
from lerobot_tag.policies.common.tokenizer import OFFLINE_PALIGEMMA_TOKENIZER_NAME
from lerobot_tag.policies.tag_smolvla.smolvlm_offline import OFFLINE_SMOLVLM_NAME

FRONT, WRIST = "observation.images.front", "observation.images.wrist"
BACKGROUND, ERASED = naming.background_key(FRONT), naming.erased_key(FRONT)
STATE_DIM, ACTION_DIM = 8, 7
BUSY_LOAD = 0.5
W = 1.25
RESULTS = Path(__file__).resolve().parent / "results" / "full_size"
PALIGEMMA_HUB_TOKENIZER = "google/paligemma-3b-pt-224"

# The offline options of each type's full size (what a user passes as --policy.<field>=...).
OFFLINE_FIELDS: dict[str, dict[str, str]] = {
    "tag_pi0": {"tokenizer_name": OFFLINE_PALIGEMMA_TOKENIZER_NAME},
    "tag_pi05": {"tokenizer_name": OFFLINE_PALIGEMMA_TOKENIZER_NAME},
    "tag_smolvla": {"vlm_model_name": OFFLINE_SMOLVLM_NAME},
}
CASES = (
    "plain (w = 1)",
    "TAG background, cached",
    "TAG black, cached",
    "TAG erase (per-frame embed)",
    "naive two-pass TAG",
)


# --- machine and memory ---------------------------------------------------------------------------------
def proc_status_gb(field: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024**2
    return float("nan")


def memory() -> dict:
    """Peak and current resident memory of this process, GB (peak: VmHWM; anon: without file-backed pages)."""
    out = {
        "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2,
        "rss_gb": proc_status_gb("VmRSS"),
        "rss_anon_gb": proc_status_gb("RssAnon"),
    }
    if torch.cuda.is_available():
        out["cuda_max_allocated_gb"] = torch.cuda.max_memory_allocated() / 1024**3
    return out


def machine() -> dict:
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "status", "--porcelain", "--", "lerobot_tag", "benchmarks/full_size.py"],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
    ).stdout.strip()
    import transformers

    import lerobot

    cpu = platform.processor() or platform.machine()
    if Path("/proc/cpuinfo").is_file():
        names = [
            ln.split(":", 1)[1].strip()
            for ln in Path("/proc/cpuinfo").read_text().splitlines()
            if ln.startswith("model name")
        ]
        cpu = names[0] if names else cpu
    load = os.getloadavg()
    info = {
        "load_avg_before": list(load),
        "busy": load[0] >= BUSY_LOAD,
        "torch_threads": torch.get_num_threads(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "mem_total_gb": os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1024**3,
        "torch": torch.__version__,
        "lerobot": lerobot.__version__,
        "transformers": transformers.__version__,
        "lerobot_tag": lerobot_tag.__version__,
        "commit": commit or None,
        "uncommitted_changes": bool(dirty),
    }
    if torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name()
    return info


def sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


# --- building ----------------------------------------------------------------------------------------------
def features(camera_res: int) -> tuple[dict, dict]:
    visual = PolicyFeature(FeatureType.VISUAL, (3, camera_res, camera_res))
    inputs = {FRONT: visual, WRIST: visual, BACKGROUND: visual, ERASED: visual}
    inputs["observation.state"] = PolicyFeature(FeatureType.STATE, (STATE_DIM,))
    return inputs, {"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))}


def config_kwargs(
    policy_type: str, size: str, dtype: str, device: str, steps: int, chunk_size: int | None, camera_res: int = 224
) -> dict:
    """The TAG config's fields of a run: the offline options at the full size, the dtype where the base has one."""
    config_cls = registry.get(policy_type).config_cls
    inputs, outputs = features(camera_res)
    kwargs = dict(model_size=size, device=device, input_features=inputs, output_features=outputs)
    kwargs[config_cls.tag_steps_field] = steps
    if size == "full":
        kwargs.update(OFFLINE_FIELDS[policy_type])
    if "dtype" in config_cls.__dataclass_fields__:
        kwargs["dtype"] = dtype
    if chunk_size:
        kwargs.update(chunk_size=chunk_size, n_action_steps=chunk_size)
    return kwargs


def smolvla_to_bfloat16(policy) -> None:
    """SmolVLA has no dtype field: LeRobot loads the VLM with ``torch_dtype="bfloat16"`` when it loads its
    weights and builds the expert from that config (so bf16 too), while the state / action projections stay
    float32. This gives a randomly built SmolVLA that layout (its forward casts to each layer's dtype)."""
    vlm_with_expert = policy.model.vlm_with_expert
    vlm_with_expert.vlm.to(torch.bfloat16)
    vlm_with_expert.lm_expert.to(torch.bfloat16)


def free_unused_lm_heads(policy) -> float:
    """GB freed by dropping pi0's / pi05's two language-model heads (PaliGemma's 257152 x 2048 and the
    expert's 257152 x 1024): LeRobot's sampler never calls them (it reads hidden states; only its checkpoint
    key fixer names ``lm_head``), so FLOPs and latency are unchanged, and a float32 model then fits beside
    other jobs in 24 GB. The build's peak (with them) is recorded before. SmolVLA's head is small and kept."""
    pwe = getattr(policy.model, "paligemma_with_expert", None)
    if pwe is None:
        return 0.0
    freed = 0
    for owner in (pwe.paligemma, pwe.gemma_expert):
        head = getattr(owner, "lm_head", None)
        if isinstance(head, torch.nn.Linear):
            freed += head.weight.numel() * head.weight.element_size()
            owner.lm_head = torch.nn.Identity()
    gc.collect()
    return freed / 1024**3


def build(policy_type: str, args, camera_res: int):
    """``(policy, seconds)``: the TAG policy at ``args.size``, random weights (seed 0)."""
    tag_type = registry.get(policy_type)
    kwargs = config_kwargs(policy_type, args.size, args.dtype, args.device, args.steps, args.chunk_size, camera_res)
    config = tag_type.config_cls(**kwargs)
    torch.manual_seed(0)
    t0 = time.perf_counter()
    try:
        with torch.device(args.device) if args.build_on_device else nullcontext():
            policy = tag_type.policy_cls(config)
    except Exception as e:  # a constructor that needs the CPU: build there, then move
        if not args.build_on_device:
            raise
        print(f"building on {args.device} failed ({type(e).__name__}: {e}); building on the CPU", file=sys.stderr)
        torch.manual_seed(0)
        t0 = time.perf_counter()
        policy = tag_type.policy_cls(config)
    if policy_type == "tag_smolvla" and args.dtype == "bfloat16":
        smolvla_to_bfloat16(policy)
    policy = policy.to(args.device).eval()
    sync(args.device)
    return policy, time.perf_counter() - t0


def observation(camera_res: int, batch_size: int, seed: int) -> dict:
    g = torch.Generator().manual_seed(seed)
    obs = {k: torch.rand(batch_size, 3, camera_res, camera_res, generator=g) for k in (FRONT, WRIST)}
    background = torch.Generator().manual_seed(99)  # one background for every observation of the "episode"
    obs[BACKGROUND] = torch.rand(1, 3, camera_res, camera_res, generator=background).expand(batch_size, -1, -1, -1)
    obs[ERASED] = obs[FRONT].flip(-1)  # "erase" embeds its image every call; any image stands in
    obs["observation.state"] = torch.rand(batch_size, STATE_DIM, generator=g) * 2 - 1
    obs["task"] = ["pick up the red block and place it in the bowl"] * batch_size
    return obs


def batches(policy, camera_res: int, batch_size: int, n: int = 2) -> list[dict]:
    pre, _ = registry.get(policy.name).make_processors(policy.config)
    return [pre(observation(camera_res, batch_size, seed)) for seed in range(n)]


def noise_like(policy, batch_size: int, device: str, seed: int = 1) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    cfg = policy.config
    return torch.randn(batch_size, cfg.chunk_size, cfg.max_action_dim, generator=g).to(device)


def uncond_batch(batch: dict) -> dict:
    """The two-pass reference's uncond observation: the guided camera replaced by the background."""
    return {**batch, FRONT: batch[BACKGROUND]}


def set_guidance(policy, mode: str, scale: float) -> None:
    policy.config.uncond_mode = mode
    policy.config.guidance_scale = scale
    policy.config.guidance_interval = None


# --- FLOPs ---------------------------------------------------------------------------------------------------
def count_flops(fn) -> int:
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


def flop_floor(policy, batch: dict, noise: torch.Tensor) -> dict:
    """FLOPs of one camera embedding (E), the prefix at batch B (P) and one expert step at B (D), counted on
    the model's own adapter hooks; the chunks' FLOPs and the floors of their ratios against plain follow."""
    model = policy.model
    steps = model.tag_num_steps()
    with torch.inference_mode():
        images, img_masks = policy._tag_preprocess_images(batch)
        inputs = policy._tag_prefix_inputs(batch)
        embed = count_flops(lambda: model.embed_images(images[:1]))
        embs = model.embed_images(images)
        held = {}
        prefix = count_flops(lambda: held.setdefault("prefix", model.tag_prefix_cache(embs, img_masks, inputs)))
        t = torch.ones(noise.shape[0], device=noise.device)
        step = count_flops(lambda: model.tag_denoise(held["prefix"], noise, t))
    cameras, guided = len(images), len(policy.config.guided_camera_keys)
    plain = cameras * embed + prefix + steps * step
    cached = cameras * embed + 2 * (prefix + steps * step)
    erase = cached + guided * embed
    return {
        "image_embed": embed,
        "prefix": prefix,
        "expert_step": step,
        "cameras": cameras,
        "guided_cameras": guided,
        "steps": steps,
        "chunk": {"plain": plain, "guided_cached": cached, "erase": erase, "two_pass": 2 * plain},
        "floor": {
            "TAG background, cached": cached / plain,
            "TAG black, cached": cached / plain,
            "TAG erase (per-frame embed)": erase / plain,
            "naive two-pass TAG": 2.0,
        },
    }


def whole_chunk_flops(policy, batch: dict, noise: torch.Tensor, two_pass) -> dict:
    """FLOPs of whole chunks, to check :func:`flop_floor`'s sum (after a warm call has filled the caches)."""
    out = {}
    with torch.inference_mode():
        set_guidance(policy, "background", W)
        policy.predict_action_chunk(batch, noise=noise.clone())  # fills the background cache
        for name, mode, scale in (("plain", "background", 1.0), ("guided_cached", "background", W)):
            set_guidance(policy, mode, scale)
            out[name] = count_flops(lambda: policy.predict_action_chunk(batch, noise=noise.clone()))
        set_guidance(policy, "erase", W)
        out["erase"] = count_flops(lambda: policy.predict_action_chunk(batch, noise=noise.clone()))
        out["two_pass"] = count_flops(lambda: two_pass(policy, batch, uncond_batch(batch), W, noise.clone()))
    return out


# --- timing --------------------------------------------------------------------------------------------------
def time_cases(policy, args, camera_res: int, batch_size: int) -> dict:
    device = args.device
    two_pass = registry.get(policy.name).reference.two_pass_tag
    data = batches(policy, camera_res, batch_size)
    noise = noise_like(policy, batch_size, device)
    calls = iter(range(10**9))

    def next_batch():
        return data[next(calls) % len(data)]

    def tag(mode: str, scale: float):
        def run():
            set_guidance(policy, mode, scale)
            policy.predict_action_chunk(next_batch(), noise=noise.clone())

        return run

    def naive():
        set_guidance(policy, "background", W)
        b = next_batch()
        two_pass(policy, b, uncond_batch(b), W, noise.clone())

    fns = dict(
        zip(CASES, (tag("background", 1.0), tag("background", W), tag("black", W), tag("erase", W), naive), strict=True)
    )
    flops = flop_floor(policy, data[0], noise)
    if args.whole_chunk_flops:
        flops["whole_chunk"] = whole_chunk_flops(policy, data[0], noise, two_pass)
    times: dict[str, list[float]] = {name: [] for name in fns}
    cpu_times: dict[str, list[float]] = {name: [] for name in fns}
    loads: list[float] = []
    load_start = os.getloadavg()[0]
    t_start = time.perf_counter()
    with torch.inference_mode():
        for fn in fns.values():
            for _ in range(args.warmup):
                fn()
        sync(device)
        for _ in range(args.rounds):
            loads.append(os.getloadavg()[0])
            for name, fn in fns.items():
                sync(device)
                t0, c0 = time.perf_counter(), time.process_time()
                fn()
                sync(device)
                times[name].append(time.perf_counter() - t0)
                cpu_times[name].append(time.process_time() - c0)
    plain, plain_cpu = times[CASES[0]], cpu_times[CASES[0]]
    results = {}
    for name, ts in times.items():
        ratios = [t / p for t, p in zip(ts, plain, strict=True)]
        # CPU time of this process (all its threads): what a call computed, much less sensitive than wall time
        # to other jobs on a shared CPU (it still counts threads spinning while they wait for each other)
        cpu_ratios = [t / p for t, p in zip(cpu_times[name], plain_cpu, strict=True)]
        results[name] = {
            "median_s": statistics.median(ts),
            "times_s": ts,
            "ratio_vs_plain": statistics.median(ratios),
            "ratio_min": min(ratios),
            "ratio_max": max(ratios),
            "cpu_times_s": cpu_times[name],
            "cpu_ratio_vs_plain": statistics.median(cpu_ratios),
            "floor": flops["floor"].get(name, 1.0),
        }
    return {
        "batch_size": batch_size,
        "load_avg_1min_at_timing_start": load_start,
        "load_avg_1min_at_timing_end": os.getloadavg()[0],
        "load_avg_1min_at_round_starts": loads,
        "timing_wall_s": time.perf_counter() - t_start,
        "flops": flops,
        "results": results,
    }


def print_timing(policy_type: str, run: dict) -> None:
    head = f"{'case':<30}{'median s':>10}{'ratio':>8}{'range':>12}{'cpu ratio':>10}{'floor':>8}"
    print(f"\n{policy_type} batch {run['batch_size']}: {head}")
    for name, r in run["results"].items():
        span = f"{r['ratio_min']:.2f}-{r['ratio_max']:.2f}"
        print(
            f"{'':>18}{name:<30}{r['median_s']:>10.3f}{r['ratio_vs_plain']:>8.2f}{span:>12}"
            f"{r['cpu_ratio_vs_plain']:>10.2f}{r['floor']:>8.2f}"
        )


# --- correctness ---------------------------------------------------------------------------------------------
def check(policy, camera_res: int, device: str) -> dict:
    """w = 1 equals LeRobot's own chunk (``reference.plain_chunk``: the base policy's method on the same
    module and weights), bit for bit; a guided chunk equals the two-pass reference (background, w = 1.25)."""
    ref = registry.get(policy.name).reference
    batch = batches(policy, camera_res, 1, n=1)[0]
    noise = noise_like(policy, 1, device)
    out = {}
    with torch.inference_mode():
        set_guidance(policy, "background", 1.0)
        tag = policy.predict_action_chunk(batch, noise=noise.clone())
        plain = ref.plain_chunk(policy, batch, noise.clone())
        out["w1_equal"] = bool(torch.equal(tag, plain))
        out["w1_max_abs_diff"] = float((tag.float() - plain.float()).abs().max())
        set_guidance(policy, "background", W)
        guided = policy.predict_action_chunk(batch, noise=noise.clone())
        norms = policy.guidance_residual_norms
        expected, expected_norms = ref.two_pass_tag(policy, batch, uncond_batch(batch), W, noise.clone())
        diff = (guided.float() - expected.float()).abs()
        out["guided_equal"] = bool(torch.equal(guided, expected))
        out["guided_max_abs_diff"] = float(diff.max())
        out["guided_max_abs_value"] = float(expected.float().abs().max())
        out["residual_norms_max_rel_diff"] = float(((norms - expected_norms).abs() / expected_norms.abs()).max())
        out["guided_differs_from_plain"] = not bool(torch.equal(guided, plain))
        out["finite"] = bool(torch.isfinite(guided).all())
    return out


# --- the user's first step: a LeRobot checkpoint through convert --------------------------------------------
def dataset_stats() -> dict:
    """Normalization stats for the state and action (every statistic pi0's and pi05's modes read)."""
    stats = {}
    for key, dim in (("observation.state", STATE_DIM), ("action", ACTION_DIM)):
        g = torch.Generator().manual_seed(len(key))
        mean = torch.randn(dim, generator=g) * 0.1
        std = torch.rand(dim, generator=g) + 0.5
        stats[key] = {"mean": mean, "std": std, "min": mean - 2 * std, "max": mean + 2 * std}
        stats[key].update({"q01": mean - 2 * std, "q99": mean + 2 * std, "q10": mean - std, "q90": mean + std})
    return stats


def first_step(policy_type: str, args, camera_res: int, workdir: Path) -> dict:
    """A LeRobot ``PI0Policy`` / ``PI05Policy`` of full size with random weights, saved with LeRobot's
    ``save_pretrained`` and its own processors (their hub tokenizer stood in for), converted with the type's
    ``convert``, loaded strictly as the TAG type: its chunk at w = 1 must be LeRobot's, bit for bit."""
    import importlib

    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_tag.policies.common.convert import ConvertConfig
    from lerobot_tag.policies.common.tokenizer import standing_in_for

    tag_type = registry.get(policy_type)
    base_name = tag_type.base_type
    base_processors = getattr(
        importlib.import_module(f"lerobot.policies.{base_name}.processor_{base_name}"),
        f"make_{base_name}_pre_post_processors",
    )
    inputs, outputs = features(camera_res)
    base_config = tag_type.base_config_cls(
        device=args.device,
        dtype=args.dtype,
        input_features={k: v for k, v in inputs.items() if k in (FRONT, WRIST, "observation.state")},
        output_features=outputs,
        **{tag_type.config_cls.tag_steps_field: args.steps},
    )
    timings, mem = {}, {}
    base_dir, tag_dir = workdir / f"{base_name}_random", workdir / f"{policy_type}_converted"
    raw = observation(camera_res, 1, seed=0)
    raw = {k: v for k, v in raw.items() if k not in (BACKGROUND, ERASED)}
    noise = None

    t0 = time.perf_counter()
    torch.manual_seed(0)
    base = tag_type.base_policy_cls(base_config).eval()
    timings["lerobot_build_s"] = time.perf_counter() - t0
    mem["after_lerobot_build"] = memory()
    with standing_in_for(PALIGEMMA_HUB_TOKENIZER, OFFLINE_PALIGEMMA_TOKENIZER_NAME):
        pre, post = base_processors(base_config, dataset_stats=dataset_stats())
    t0 = time.perf_counter()
    base.save_pretrained(base_dir)
    pre.save_pretrained(base_dir)
    post.save_pretrained(base_dir)
    timings["lerobot_save_s"] = time.perf_counter() - t0
    with torch.inference_mode():
        base_batch = pre(dict(raw))
        noise = noise_like(base, 1, args.device)
        t0 = time.perf_counter()
        base_chunk = base.predict_action_chunk(base_batch, noise=noise.clone())
        timings["lerobot_chunk_s"] = time.perf_counter() - t0
        base_actions = post(base_chunk)
    del base
    gc.collect()

    convert = importlib.import_module(tag_type.convert_module).convert
    # The converted processors must tokenize offline too: the TAG config names the stand-in tokenizer.
    tag_config = tag_type.config_cls.from_base_config(
        PreTrainedConfig.from_pretrained(base_dir), tokenizer_name=OFFLINE_PALIGEMMA_TOKENIZER_NAME
    )
    t0 = time.perf_counter()
    convert(ConvertConfig(pretrained_path=str(base_dir), output_dir=str(tag_dir)), config=tag_config)
    timings["convert_s"] = time.perf_counter() - t0
    mem["after_convert"] = memory()
    gc.collect()

    t0 = time.perf_counter()
    policy = tag_type.policy_cls.from_pretrained(tag_dir)  # strict
    timings["tag_load_s"] = time.perf_counter() - t0
    tag_pre, tag_post = make_pre_post_processors(policy.config, pretrained_path=str(tag_dir))
    with torch.inference_mode():
        tag_batch = tag_pre(dict(raw))
        set_guidance(policy, "black", 1.0)
        t0 = time.perf_counter()
        tag_chunk = policy.predict_action_chunk(tag_batch, noise=noise.clone())
        timings["tag_chunk_w1_s"] = time.perf_counter() - t0
        tag_actions = tag_post(tag_chunk)
        set_guidance(policy, "black", W)
        t0 = time.perf_counter()
        guided = policy.predict_action_chunk(tag_batch, noise=noise.clone())
        timings["tag_chunk_guided_black_s"] = time.perf_counter() - t0
    tokens = "observation.language.tokens"
    result = {
        "tokens_equal": bool(torch.equal(base_batch[tokens], tag_batch[tokens])),
        "state_equal": bool(torch.equal(base_batch["observation.state"], tag_batch["observation.state"])),
        "chunk_equal_w1": bool(torch.equal(base_chunk, tag_chunk)),
        "actions_equal_w1": bool(torch.equal(base_actions, tag_actions)),
        "guided_finite": bool(torch.isfinite(guided).all()),
        "guided_differs": not bool(torch.equal(guided, tag_chunk)),
        "tag_preprocessor_steps": [type(s).__name__ for s in tag_pre.steps],
        "checkpoint_gb": sum(f.stat().st_size for f in tag_dir.iterdir()) / 1024**3,
    }
    return {"timings": timings, "memory": mem, "result": result}


# --- main ----------------------------------------------------------------------------------------------------
def run(policy_type: str, args, info: dict) -> dict:
    camera_res = args.camera_res or (64 if args.size == "tiny" else 224)
    out = {
        "benchmark": "full_size",
        "mode": args.mode,
        "policy_type": policy_type,
        "model_size": args.size,
        "dtype": args.dtype,
        "device": args.device,
        "camera_res": camera_res,
        "num_steps": args.steps,
        "guidance_scale": W,
        "machine": info,
    }
    if args.mode == "first_step":
        with tempfile.TemporaryDirectory(dir=args.workdir) as tmp:
            out["first_step"] = first_step(policy_type, args, camera_res, Path(tmp))
        print(json.dumps(out["first_step"], indent=1))
    else:
        policy, build_s = build(policy_type, args, camera_res)
        out.update(
            build_s=build_s,
            memory_after_build=memory(),
            params_M=sum(p.numel() for p in policy.parameters()) / 1e6,
            params_dtypes=sorted({str(p.dtype) for p in policy.parameters()}),
            chunk_size=policy.config.chunk_size,
        )
        print(f"{policy_type}: built in {build_s:.1f} s, {out['params_M']:.1f}M parameters, {memory()}", flush=True)
        if not args.keep_lm_heads:
            out["lm_heads_freed_gb"] = free_unused_lm_heads(policy)
            out["memory_after_freeing_lm_heads"] = memory()
        if args.mode == "check":
            out["check"] = check(policy, camera_res, args.device)
            print(json.dumps(out["check"], indent=1))
        else:
            out["rounds"], out["warmup"] = args.rounds, args.warmup
            out["runs"] = []
            for batch_size in args.batch_size:
                timing = time_cases(policy, args, camera_res, batch_size)
                out["runs"].append(timing)
                print_timing(policy_type, timing)
        del policy
    out["memory_end"] = memory()
    out["machine"] = {**info, "load_avg_after": list(os.getloadavg())}
    gc.collect()
    return out


def output_name(args, policy_type: str) -> str:
    mode = "" if args.mode == "time" else f"_{args.mode}"
    return f"{policy_type}_{args.size}_{args.dtype}_{args.device.split(':')[0]}{mode}.json"


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="tag_pi0", choices=[*registry.names(), "all"])
    parser.add_argument("--size", default="full", choices=["full", "tiny"])
    parser.add_argument("--dtype", default=None, choices=["float32", "bfloat16"], help="default: float32")
    parser.add_argument("--device", default="cpu")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--check", dest="mode", action="store_const", const="check", help="correctness, not timing")
    mode.add_argument(
        "--first-step",
        dest="mode",
        action="store_const",
        const="first_step",
        help="a LeRobot checkpoint through convert (tag_pi0, tag_pi05; default dtype bfloat16)",
    )
    parser.set_defaults(mode="time")
    parser.add_argument("--steps", type=int, default=None, help="Euler steps (default 10; 2 for --check/--first-step)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds, one timed call per case each")
    parser.add_argument("--warmup", type=int, default=1, help="untimed calls per case before the rounds")
    parser.add_argument("--batch-size", type=int, nargs="+", default=[1])
    parser.add_argument("--camera-res", type=int, default=None, help="camera pixels (default 224; tiny 64)")
    parser.add_argument("--chunk-size", type=int, default=None, help="default: the policy's (50)")
    parser.add_argument("--whole-chunk-flops", action="store_true", help="also count whole chunks' FLOPs")
    parser.add_argument(
        "--keep-lm-heads",
        action="store_true",
        help="keep pi0's / pi05's unused language-model heads after the build (default: freed, 3.2 GB in float32)",
    )
    parser.add_argument(
        "--build-on-device",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="create the parameters on --device (fast random init on a GPU); default: on for cuda",
    )
    parser.add_argument("--out", type=Path, default=RESULTS, help="folder of the JSON files")
    parser.add_argument("--workdir", type=Path, default=None, help="--first-step's checkpoints (a temporary folder)")
    args = parser.parse_args(argv)
    if args.dtype is None:
        args.dtype = "bfloat16" if args.mode == "first_step" else "float32"
    if args.steps is None:
        args.steps = 10 if args.mode == "time" else 2
    if args.build_on_device is None:
        args.build_on_device = args.device.startswith("cuda")
    if args.mode == "first_step" and args.policy not in ("tag_pi0", "tag_pi05", "all"):
        parser.error("--first-step converts LeRobot's PI0Policy / PI05Policy: --policy tag_pi0 or tag_pi05")
    return args


def main(argv=None) -> None:
    args = parse_args(argv)
    info = machine()
    if args.device == "cpu" and info["busy"]:
        print(
            f"warning: load average {info['load_avg_before'][0]:.2f} >= {BUSY_LOAD}: the machine is busy, and load "
            "compresses the ratios; rerun on a quiet machine before quoting them.",
            file=sys.stderr,
        )
    types = registry.names() if args.policy == "all" else (args.policy,)
    if args.mode == "first_step":
        types = tuple(t for t in types if t in ("tag_pi0", "tag_pi05"))
    args.out.mkdir(parents=True, exist_ok=True)
    for policy_type in types:
        out = run(policy_type, args, info)
        path = args.out / output_name(args, policy_type)
        path.write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {path}")
        info = machine()


if __name__ == "__main__":
    main()
