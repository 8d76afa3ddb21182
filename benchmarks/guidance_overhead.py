"""Latency of one action chunk: the plain policy vs TAG vs the naive two-pass TAG (same model, batch 1).

    python benchmarks/guidance_overhead.py                          # tag_pi0, tiny size, on the CPU
    python benchmarks/guidance_overhead.py --policy tag_pi05        # or tag_smolvla
    python benchmarks/guidance_overhead.py --policy all             # the three, one after the other
    python benchmarks/guidance_overhead.py --chunk-size 10          # the tag_clutter recipe's chunk
    python benchmarks/guidance_overhead.py --size full              # full size (random weights), bf16 on a GPU
    # (offline: PaliGemma's tokenizer stand-in and the local SmolVLM2-500M; benchmarks/full_size.py measures more)
    python benchmarks/guidance_overhead.py --guiders apg cfg_zero_star cfg_rescale   # guidance variants too

Prints a table and a JSON line per policy; a ratio is the median over rounds of the case's median
against plain's median in the same round, with the range over rounds. "plain" is the TAG policy at
w = 1, which is the LeRobot policy bit for bit (tests/policy/test_guidance.py). "background, cached"
is the steady state within an episode (the background embedding is cached); "first call" includes
embedding the background; "first half" guides only the steps with t in (0.5, 1] (guidance_interval).
Cases alternate in rounds (ABAB...), so drift on the machine hits every case alike; the JSON records
the load average and torch's thread count, and a busy machine (load >= 0.5) is warned about, because
load compresses the ratios. Goals: guided <= 1.3x plain on the CPU at the tiny size, <= 1.15x on a GPU.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import torch

from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig
from lerobot.policies.factory import get_policy_class

import lerobot_tag
from lerobot_tag import naming, registry
from lerobot_tag.guidance.guiders import APGConfig, CFGConfig, CFGZeroStarConfig
from lerobot_tag.policies.common.tokenizer import OFFLINE_PALIGEMMA_TOKENIZER_NAME
from lerobot_tag.policies.tag_smolvla.smolvlm_offline import OFFLINE_SMOLVLM_NAME

FRONT, WRIST = "observation.images.front", "observation.images.wrist"
# The guidance variants --guiders can time, at their settings' defaults (APG with the paper's momentum).
GUIDERS = {
    "cfg_rescale": CFGConfig(guidance_rescale=0.7),
    "apg": APGConfig(eta=0.0, momentum=-0.5),
    "cfg_zero_star": CFGZeroStarConfig(),
}
POLICY_TYPES = registry.names()
# Random weights at full size need no hub: tag_pi0 / tag_pi05 tokenize with a stand-in of PaliGemma's
# tokenizer, tag_smolvla builds SmolVLM2-500M's shapes from a local config.
FULL_SIZE_OFFLINE = {
    "tag_pi0": {"tokenizer_name": OFFLINE_PALIGEMMA_TOKENIZER_NAME},
    "tag_pi05": {"tokenizer_name": OFFLINE_PALIGEMMA_TOKENIZER_NAME},
    "tag_smolvla": {"vlm_model_name": OFFLINE_SMOLVLM_NAME},
}
BUSY_LOAD = 0.5


def build(policy_type: str, size: str, device: str, camera_res: int, chunk_size: int | None = None):
    visual = PolicyFeature(FeatureType.VISUAL, (3, camera_res, camera_res))
    config_cls = PreTrainedConfig.get_choice_class(policy_type)
    kwargs = dict(
        model_size=size,
        device=device,
        input_features={
            FRONT: visual,
            WRIST: visual,
            naming.background_key(FRONT): visual,
            "observation.state": PolicyFeature(FeatureType.STATE, (8,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (7,))},
    )
    kwargs[config_cls.tag_steps_field] = 10
    if chunk_size:
        kwargs.update(chunk_size=chunk_size, n_action_steps=chunk_size)
    if size == "full":  # nothing from the hub: the offline options of docs/policy.md, "Full size offline"
        kwargs.update(FULL_SIZE_OFFLINE.get(policy_type, {}))
    if size == "full" and device == "cuda" and "dtype" in {f for f in config_cls.__dataclass_fields__}:
        kwargs["dtype"] = "bfloat16"
    torch.manual_seed(0)
    return get_policy_class(policy_type)(config_cls(**kwargs)).eval()


def observation(camera_res: int, seed: int) -> dict:
    g = torch.Generator().manual_seed(seed)
    obs = {k: torch.rand(1, 3, camera_res, camera_res, generator=g) for k in (FRONT, WRIST)}
    background = torch.Generator().manual_seed(99)  # one background for every observation of the "episode"
    obs[naming.background_key(FRONT)] = torch.rand(1, 3, camera_res, camera_res, generator=background)
    obs["observation.state"] = torch.rand(1, 8, generator=g) * 2 - 1
    obs["task"] = ["go to the red block"]
    return obs


def timed(fn, device: str, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        if device == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        fn()
        if device == "cuda":
            torch.cuda.synchronize()
        out.append(time.perf_counter() - t0)
    return out


def machine() -> dict:
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=Path(__file__).parent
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
    info = {
        "load_avg_1min": os.getloadavg()[0],
        "torch_threads": torch.get_num_threads(),
        "cpu": cpu,
        "torch": torch.__version__,
        "lerobot": lerobot.__version__,
        "transformers": transformers.__version__,
        "lerobot_tag": lerobot_tag.__version__,
        "commit": commit or None,
    }
    if torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name()
    return info


def run_policy(policy_type: str, args, device: str) -> dict:
    size = args.size
    camera_res = args.camera_res or (64 if size == "tiny" else 224)
    policy = build(policy_type, size, device, camera_res, args.chunk_size)
    two_pass_tag = registry.get(policy_type).reference.two_pass_tag
    from lerobot.policies.factory import make_pre_post_processors

    pre, _ = make_pre_post_processors(policy.config)
    batches = [pre(observation(camera_res, seed)) for seed in range(4)]
    for b in batches:  # "erase" embeds its image every call; any image stands in for the erased frame
        b[naming.erased_key(FRONT)] = b[FRONT].flip(-1)
    noise = torch.randn(1, policy.config.chunk_size, policy.config.max_action_dim, device=device)
    calls = iter(range(10**9))
    w = 1.25

    def batch():
        return batches[next(calls) % len(batches)]

    def tag(mode: str, scale: float = w, reset: bool = False, interval: list[float] | None = None, guider=None):
        def run():
            policy.config.uncond_mode = mode
            policy.config.guidance_scale = scale
            policy.config.guidance_interval = interval
            policy.config.guider = guider or CFGConfig()
            if reset:
                policy.reset()
            policy.predict_action_chunk(batch(), noise=noise)

        return run

    def naive():
        policy.config.guidance_scale = w
        policy.config.guidance_interval = None
        b = batch()
        uncond = dict(b)
        uncond[FRONT] = b[naming.background_key(FRONT)]
        two_pass_tag(policy, b, uncond, w, noise)

    cases = {
        "plain (w = 1)": tag("background", scale=1.0),
        "TAG background, cached": tag("background"),
        "TAG black, cached": tag("black"),
        "TAG background, first call": tag("background", reset=True),
        "TAG erase (per-frame embed)": tag("erase"),
        "TAG background, first half": tag("background", interval=[0.5, 1.0]),
        "naive two-pass TAG": naive,
    }
    for name in args.guiders:  # guidance variants (--policy.guider), each at its defaults
        cases[f"TAG background, guider {name}"] = tag("background", guider=GUIDERS[name])
    if args.schedules:  # the other schedules of the results page's sweep (lerobot_tag.experiment.plan.INTERVALS)
        cases["TAG background, second half"] = tag("background", interval=[0.0, 0.5])
        cases["TAG background, middle"] = tag("background", interval=[0.25, 0.75])
    samples: dict[str, list[float]] = {name: [] for name in cases}
    round_medians: dict[str, list[float]] = {name: [] for name in cases}
    with torch.inference_mode():
        for fn in cases.values():
            timed(fn, device, args.warmup)
        per_round = max(1, args.repeats // args.rounds)
        for _ in range(args.rounds):
            for name, fn in cases.items():
                times = timed(fn, device, per_round)
                samples[name] += times
                round_medians[name].append(statistics.median(times))
    plain = round_medians["plain (w = 1)"]
    results = {}
    print(
        f"\n{policy_type}: model_size={size} device={device} batch=1 steps=10 camera={camera_res}px "
        f"chunk={policy.config.chunk_size} threads={torch.get_num_threads()} rounds={args.rounds}"
    )
    print(f"{'case':<40}{'median ms':>12}{'ratio':>8}{'round range':>16}")
    for name, s in samples.items():
        # Each round's median against plain's median of the same round: drift between rounds cancels.
        ratios = [m / b for m, b in zip(round_medians[name], plain, strict=True)]
        ratio = statistics.median(ratios)
        results[name] = {
            "median_ms": statistics.median(s) * 1e3,
            "ratio_vs_plain": ratio,
            "ratio_min": min(ratios),
            "ratio_max": max(ratios),
            "n": len(s),
        }
        print(f"{name:<40}{statistics.median(s) * 1e3:>12.2f}{ratio:>8.2f}{min(ratios):>8.2f}-{max(ratios):.2f}")
    return {
        "benchmark": "guidance_overhead",
        "policy_type": policy_type,
        "model_size": size,
        "device": device,
        "guidance_scale": w,
        "chunk_size": policy.config.chunk_size,
        "params_M": sum(p.numel() for p in policy.parameters()) / 1e6,
        "rounds": args.rounds,
        "results": results,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="tag_pi0", choices=[*POLICY_TYPES, "all"])
    parser.add_argument("--size", default="tiny", choices=["tiny", "full"])
    parser.add_argument("--device", default=None, help="cpu or cuda (default: cuda if available)")
    parser.add_argument("--repeats", type=int, default=60, help="timed calls per case, over all rounds")
    parser.add_argument("--rounds", type=int, default=12, help="ABAB rounds the repeats are split into")
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--camera-res", type=int, default=None, help="camera pixels (default: model resolution)")
    parser.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        help="actions per chunk (default: the policy's, 50; the tag_clutter recipe uses 10)",
    )
    parser.add_argument(
        "--guiders",
        nargs="*",
        default=[],
        choices=sorted(GUIDERS),
        help="also time these guidance variants (--policy.guider.type) against plain and TAG's default rule",
    )
    parser.add_argument(
        "--schedules",
        action="store_true",
        help="also time the second-half and middle guidance intervals (the results page's sweep)",
    )
    args = parser.parse_args()
    device = args.device or ("cuda" if torch.cuda.is_available() else "cpu")
    info = machine()
    if device == "cpu" and info["load_avg_1min"] >= BUSY_LOAD:
        print(
            f"warning: load average {info['load_avg_1min']:.2f} >= {BUSY_LOAD}: the machine is busy, and load "
            "compresses the ratios; rerun on a quiet machine before quoting them.",
            file=sys.stderr,
        )
    for policy_type in POLICY_TYPES if args.policy == "all" else (args.policy,):
        out = run_policy(policy_type, args, device)
        out["machine"] = {**info, "load_avg_1min_after": os.getloadavg()[0]}
        print(json.dumps(out))


if __name__ == "__main__":
    main()
