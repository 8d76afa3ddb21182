"""Does a checkpoint read its instruction, and how far does guidance move it? A cheap check
before spending evaluation time on a checkpoint.

For the first observation of a batch of held-out episodes, the first action chunk is computed
with the same noise (a) for the real instruction, (b) with a distractor named instead, and (c)
at each guidance scale and uncond mode. The mean L2 change of the chunk (normalized action
space, the first ``n_action_steps`` steps, xyz) is reported against (a): a policy that grounds
moves far when another block is named; guidance at w = 1.25 should move it by a fraction of that.

    python -m lerobot_tag.experiment.sensitivity --policy_path=outputs/.../pretrained_model \
        [--num_distractors=3] [--episodes=20] [--scales 1.25 2 3 8] [--modes background black]

Any TAG policy type loads (tag_pi0, tag_pi05, tag_smolvla). ``lerobot-tag-experiment`` runs it on every
trained run (its ``sensitivity`` stage) and the results page reports, per run, whether it grounds.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable

import torch

from .plan import MODE_STREAMS

# A run grounds when naming a distractor moves its chunk by at least this fraction of the chunk's norm. The
# threshold sits in the gap the tiny runs of the 10k recipe showed: 0.27 and below for every run whose unguided
# success stayed near chance, 0.35 and above for those that learnt the instruction. The pages print each run's
# ratio (and its curve over checkpoints): a ratio near the threshold is a weak reader, not a verdict.
GROUNDING_RATIO = 0.3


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


def grounds(result: dict) -> bool:
    """Whether a :func:`chunk_sensitivity` result shows a policy that reads its instruction."""
    return result["instruction_change"] >= GROUNDING_RATIO * result["chunk_norm"]


def load_policy(policy_path: str):
    """A saved TAG policy of any type, in eval mode, with its preprocessor."""
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    import lerobot_tag  # noqa: F401  (registers the TAG policy types)

    policy_type = PreTrainedConfig.from_pretrained(policy_path).type
    policy = get_policy_class(policy_type).from_pretrained(policy_path).eval()
    pre, _ = make_pre_post_processors(policy.config, pretrained_path=policy_path)
    return policy, pre


def measure(
    policy_path: str,
    num_distractors: int = 3,
    image_size: int = 64,
    episodes: int = 20,
    seed: int = 100_000,
    scales: tuple[float, ...] = (1.25, 2.0, 3.0, 8.0),
    modes: tuple[str, ...] = ("background", "black"),
    background_source: str = "render",
) -> dict:
    """:func:`chunk_sensitivity` on the first observation of ``episodes`` held-out reach scenes of tag_clutter,
    with the scene's first distractor named instead of the target; ``background_source`` is the env's (an
    inpainted arm guides with an inpainted background)."""
    from lerobot.envs.factory import make_env, make_env_config
    from lerobot.envs.utils import preprocess_observation

    from ..envs.tasks import instruction

    if num_distractors < 1:
        raise ValueError("num_distractors must be at least 1: the check names a distractor instead of the target.")
    bad = [m for m in modes if m not in MODE_STREAMS]
    if bad:
        raise ValueError(f"Unknown uncond modes {bad}; use some of {list(MODE_STREAMS)}.")
    policy, pre = load_policy(str(policy_path))
    streams = {s: True for m in modes if (s := MODE_STREAMS[m])}
    env_cfg = make_env_config(
        "tag_clutter",
        task="reach",
        num_distractors=num_distractors,
        image_size=image_size,
        stream_cameras=["front"],
        background_source=background_source,
        **streams,
    )
    vec = make_env(env_cfg, n_envs=episodes)["tag_clutter"][0]
    try:
        obs, _ = vec.reset(seed=list(range(seed, seed + episodes)))
        layouts = vec.get_attr("layout")
        tasks = [instruction("reach", lay.target) for lay in layouts]
        other = [instruction("reach", lay.objects[1]) for lay in layouts]  # a block that is in the scene
        result = chunk_sensitivity(policy, pre, preprocess_observation(obs), tasks, other, list(scales), list(modes))
    finally:
        vec.close()
    return {
        "policy_type": policy.config.type,
        "n_action_steps": policy.config.n_action_steps,
        "num_distractors": num_distractors,
        "first_episode_seed": seed,
        **result,
        "grounds": grounds(result),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy_path", required=True)
    p.add_argument("--num_distractors", type=int, default=3)
    p.add_argument("--image_size", type=int, default=64)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=100_000, help="first episode seed (held out from recording)")
    p.add_argument("--scales", type=float, nargs="+", default=[1.25, 2.0, 3.0, 8.0])
    p.add_argument("--modes", nargs="+", default=["background", "black"])
    args = p.parse_args()
    try:
        result = measure(
            args.policy_path,
            args.num_distractors,
            args.image_size,
            args.episodes,
            args.seed,
            tuple(args.scales),
            tuple(args.modes),
        )
    except ValueError as e:
        raise SystemExit(str(e)) from e
    steps = result["n_action_steps"]
    print(f"\n| chunk change (mean L2, normalized xyz, {steps} steps) | value |\n|---|---|")
    print(f"| chunk norm | {result['chunk_norm']:.3f} |")
    print(f"| a distractor named instead | {result['instruction_change']:.3f} |")
    for mode, by_w in result["guidance_change"].items():
        for w, v in by_w.items():
            print(f"| w = {w}, {mode} | {v:.3f} |")
    verdict = "reads its instruction" if result["grounds"] else "does NOT read its instruction"
    print(
        f"{result['policy_type']} {verdict} (a distractor named moves the chunk by "
        f"{result['instruction_change'] / result['chunk_norm']:.2f} of its norm; threshold {GROUNDING_RATIO})"
    )
    print(json.dumps({"policy_path": args.policy_path, **result}))


if __name__ == "__main__":
    main()
