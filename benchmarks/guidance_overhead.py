"""Latency of one action chunk: plain pi0 vs tag_pi0 vs the naive two-pass TAG (same model, batch 1).

    python benchmarks/guidance_overhead.py                 # tiny size on the CPU
    python benchmarks/guidance_overhead.py --size full     # full pi0 (random weights), on a GPU if present

Prints a table and a JSON line. ``tag_pi0 (background, cached)`` is the steady state within an
episode (the background embedding is cached); ``first call`` includes embedding the background.
The goal: tag_pi0 at most 1.3x plain pi0 on a CPU and 1.25x on a GPU; the naive method costs ~2x.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.policies.pi0.modeling_pi0 import PI0Policy

from lerobot_tag import naming
from lerobot_tag.policies.tag_pi0.configuration_tag_pi0 import TAGPI0Config
from lerobot_tag.policies.tag_pi0.modeling_tag_pi0 import TAGPI0Policy
from lerobot_tag.policies.tag_pi0.processor_tag_pi0 import make_tag_pi0_pre_post_processors
from lerobot_tag.policies.tag_pi0.reference import two_pass_tag

FRONT, WRIST = "observation.images.front", "observation.images.wrist"


def build(size: str, device: str, camera_res: int) -> TAGPI0Policy:
    visual = PolicyFeature(FeatureType.VISUAL, (3, camera_res, camera_res))
    cfg = TAGPI0Config(
        model_size=size,
        device=device,
        dtype="bfloat16" if size == "full" and device == "cuda" else "float32",
        num_inference_steps=10,
        input_features={
            FRONT: visual,
            WRIST: visual,
            naming.background_key(FRONT): visual,
            "observation.state": PolicyFeature(FeatureType.STATE, (8,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (7,))},
    )
    torch.manual_seed(0)
    return TAGPI0Policy(cfg).eval()


def observation(camera_res: int, seed: int) -> dict:
    g = torch.Generator().manual_seed(seed)
    obs = {k: torch.rand(1, 3, camera_res, camera_res, generator=g) for k in (FRONT, WRIST)}
    obs[naming.background_key(FRONT)] = torch.rand(1, 3, camera_res, camera_res, generator=torch.Generator().manual_seed(99))
    obs["observation.state"] = torch.rand(1, 8, generator=g)
    obs["task"] = ["go to the red block"]
    return obs


def timed(fn, device: str, repeats: int, warmup: int) -> list[float]:
    for _ in range(warmup):
        fn()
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", default="tiny", choices=["tiny", "full"])
    parser.add_argument("--device", default=None, help="cpu or cuda (default: cuda if available)")
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--camera-res", type=int, default=None, help="camera pixels (default: model resolution)")
    args = parser.parse_args()
    device = args.device or ("cuda" if torch.cuda.is_available() else "cpu")
    policy = build(args.size, device, args.camera_res or (64 if args.size == "tiny" else 224))
    res = policy.config.image_resolution[0]
    cam_res = args.camera_res or res
    pre, _ = make_tag_pi0_pre_post_processors(policy.config)
    batches = [pre(observation(cam_res, seed)) for seed in range(4)]
    for b in batches:  # "erase" embeds its image every call; any image stands in for the erased frame
        b[naming.erased_key(FRONT)] = b[FRONT].flip(-1)
    noise = torch.randn(1, policy.config.chunk_size, policy.config.max_action_dim, device=device)
    calls = iter(range(10**9))

    def batch():
        return batches[next(calls) % len(batches)]

    def plain():
        PI0Policy.predict_action_chunk(policy, batch(), noise=noise)

    def tag(mode: str, reset: bool = False):
        def run():
            policy.config.uncond_mode = mode
            if reset:
                policy.reset()
            policy.predict_action_chunk(batch(), noise=noise)

        return run

    def naive():
        b = batch()
        uncond = dict(b)
        uncond[FRONT] = b[naming.background_key(FRONT)]
        two_pass_tag(policy, b, uncond, policy.config.guidance_scale, noise)

    cases = {
        "pi0 (plain)": plain,
        "tag_pi0 background, cached": tag("background"),
        "tag_pi0 black, cached": tag("black"),
        "tag_pi0 background, first call": tag("background", reset=True),
        "tag_pi0 erase (per-frame embed)": tag("erase"),
        "naive two-pass TAG": naive,
    }

    results = {}
    with torch.inference_mode():
        # Interleave rounds so that drift on a shared machine hits every case alike.
        samples = {name: [] for name in cases}
        rounds = 3
        for _ in range(rounds):
            for name, fn in cases.items():
                samples[name] += timed(fn, device, max(1, args.repeats // rounds), args.warmup)
    base = statistics.median(samples["pi0 (plain)"])
    print(f"\nguidance overhead: model_size={args.size} device={device} batch=1 steps=10 "
          f"images={res}px chunk={policy.config.chunk_size} threads={torch.get_num_threads()}")
    print(f"{'case':<36}{'median ms':>12}{'ratio':>8}")
    for name, s in samples.items():
        med = statistics.median(s)
        results[name] = {"median_ms": med * 1e3, "ratio_vs_pi0": med / base, "n": len(s)}
        print(f"{name:<36}{med * 1e3:>12.2f}{med / base:>8.2f}")
    print(json.dumps({"benchmark": "guidance_overhead", "model_size": args.size, "device": device,
                      "params_M": sum(p.numel() for p in policy.parameters()) / 1e6, "results": results}))


if __name__ == "__main__":
    main()
