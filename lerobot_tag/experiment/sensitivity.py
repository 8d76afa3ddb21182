"""Does a checkpoint read its instruction, and how far does guidance move it? A cheap check
before spending evaluation time on a checkpoint.

For the first observation of a batch of held-out episodes, the first action chunk is computed
with the same noise (a) for the real instruction, (b) with a distractor named instead, and (c)
at each guidance scale and uncond mode. The mean L2 change of the chunk (normalized action
space, the first ``n_action_steps`` steps, xyz) is reported against (a): a policy that grounds
moves far when another block is named; guidance at w = 1.25 should move it by a fraction of that.

    python -m lerobot_tag.experiment.sensitivity --policy_path=outputs/.../pretrained_model \
        [--num_distractors=3] [--episodes=20] [--scales 1.25 2 3 8] [--modes background black]
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable

import torch

from .plan import MODE_STREAMS


def chunk_sensitivity(
    policy,
    preprocess: Callable[[dict], dict],
    observation: dict,
    tasks: list[str],
    other_tasks: list[str],
    scales: list[float],
    modes: list[str],
    seed: int = 0,
) -> dict:
    """Mean chunk change for another instruction and for each (mode, scale); restores the
    policy's guidance settings afterwards."""
    cfg = policy.config
    saved = (cfg.guidance_scale, cfg.uncond_mode)
    steps = cfg.n_action_steps

    def chunk(task_list: list[str], w: float, mode: str) -> torch.Tensor:
        cfg.guidance_scale, cfg.uncond_mode = w, mode
        policy.reset()
        batch = preprocess({**observation, "task": list(task_list)})
        torch.manual_seed(seed)
        return policy.predict_action_chunk(batch)[:, :steps, :3]

    def change(a: torch.Tensor, b: torch.Tensor) -> float:
        return float((a - b).flatten(1).norm(dim=1).mean())

    try:
        base = chunk(tasks, 1.0, modes[0])
        out = {
            "episodes": len(tasks),
            "chunk_norm": float(base.flatten(1).norm(dim=1).mean()),
            "instruction_change": change(chunk(other_tasks, 1.0, modes[0]), base),
            "guidance_change": {m: {f"{w:g}": change(chunk(tasks, w, m), base) for w in scales} for m in modes},
        }
    finally:
        cfg.guidance_scale, cfg.uncond_mode = saved
        policy.reset()
    return out


def main() -> None:
    from lerobot.envs.factory import make_env, make_env_config
    from lerobot.envs.utils import preprocess_observation
    from lerobot.policies.factory import make_pre_post_processors

    import lerobot_tag  # noqa: F401  (registers tag_clutter and tag_pi0)

    from ..envs.tasks import instruction
    from ..policies.tag_pi0.modeling_tag_pi0 import TAGPI0Policy

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy_path", required=True)
    p.add_argument("--num_distractors", type=int, default=3)
    p.add_argument("--image_size", type=int, default=64)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=100_000, help="first episode seed (held out from recording)")
    p.add_argument("--scales", type=float, nargs="+", default=[1.25, 2.0, 3.0, 8.0])
    p.add_argument("--modes", nargs="+", default=["background", "black"])
    args = p.parse_args()
    if args.num_distractors < 1:
        raise SystemExit("--num_distractors must be at least 1: the check names a distractor instead of the target.")
    bad = [m for m in args.modes if m not in MODE_STREAMS]
    if bad:
        raise SystemExit(f"Unknown uncond modes {bad}; use some of {list(MODE_STREAMS)}.")

    policy = TAGPI0Policy.from_pretrained(args.policy_path).eval()
    pre, _ = make_pre_post_processors(policy.config, pretrained_path=args.policy_path)
    streams = {s: True for m in args.modes if (s := MODE_STREAMS[m])}
    env_cfg = make_env_config("tag_clutter", task="reach", num_distractors=args.num_distractors,
                              image_size=args.image_size, stream_cameras=["front"], **streams)
    vec = make_env(env_cfg, n_envs=args.episodes)["tag_clutter"][0]
    try:
        obs, _ = vec.reset(seed=list(range(args.seed, args.seed + args.episodes)))
        layouts = vec.get_attr("layout")
        tasks = [instruction("reach", lay.target) for lay in layouts]
        # Name the first distractor instead: a block that is in the scene.
        other = [instruction("reach", lay.objects[1]) for lay in layouts]
        result = chunk_sensitivity(policy, pre, preprocess_observation(obs), tasks, other, args.scales, args.modes)
    finally:
        vec.close()
    print(f"\n| chunk change (mean L2, normalized xyz, {policy.config.n_action_steps} steps) | value |\n|---|---|")
    print(f"| chunk norm | {result['chunk_norm']:.3f} |")
    print(f"| a distractor named instead | {result['instruction_change']:.3f} |")
    for mode, by_w in result["guidance_change"].items():
        for w, v in by_w.items():
            print(f"| w = {w}, {mode} | {v:.3f} |")
    print(json.dumps({"policy_path": args.policy_path, "num_distractors": args.num_distractors, **result}))


if __name__ == "__main__":
    main()
