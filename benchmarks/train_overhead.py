"""Training cost of TAG's calibration: tag_pi0 (counterfactual_prob 0.1) vs plain pi0 training.

    MUJOCO_GL=egl python benchmarks/train_overhead.py [--steps 40] [--rounds 3]

Both arms train the same tiny model on the same demonstrations (same seeds) through LeRobot's own
pieces, as ``lerobot-train`` does: ``LeRobotDataset`` with the policy's delta timestamps, a
``DataLoader`` with one worker, the policy's pre-processor, forward, backward, AdamW step.

- ``pi0``: counterfactual_prob 0 on the dataset a pi0 user records (cameras only).
- ``tag_pi0``: counterfactual_prob 0.1 on the same demonstrations with the ``front_erased`` stream in
  the dataset's frame store (``lerobot-tag-record``'s default): only swapped samples read it.
- ``tag_pi0 (image feature)`` / ``(video feature)``: the stream as a LeRobot feature, PNG or AV1
  (``--stream_storage=image|video``): LeRobot decodes it for every sample, swapped or not.

Arms alternate (ABAB...) so that load from other jobs hits both alike; the table reports the median
steps/s of each arm and their ratio. Prints a table and a JSON line.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import torch

# arm -> (dataset, counterfactual_prob); dataset -> how its erased stream is stored (None: absent)
ARMS = {
    "pi0": ("cameras", 0.0),
    "tag_pi0": ("erased_sidecar", 0.1),
    "tag_pi0 (image feature)": ("erased_image", 0.1),
    "tag_pi0 (video feature)": ("erased_video", 0.1),
}
STORAGE = {"cameras": None, "erased_sidecar": "sidecar", "erased_image": "image", "erased_video": "video"}


def record(root: Path, storage: str | None, episodes: int) -> None:
    if (root / "meta" / "info.json").is_file():
        return
    streams = (
        [] if storage is None else ["--env.erased=true", "--env.stream_cameras=[front]", f"--stream_storage={storage}"]
    )
    subprocess.run(
        [
            str(Path(sys.executable).parent / "lerobot-tag-record"),
            "--env.task=reach",
            "--env.image_size=64",
            "--counterfactual=false",
            *streams,
            f"--num_episodes={episodes}",
            f"--root={root}",
            f"--repo_id=local/bench_{root.name}",
            "--seed=0",
        ],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def make_training(root: Path, prob: float, batch_size: int):
    from lerobot.configs import FeatureType
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.utils.feature_utils import dataset_to_policy_features

    from lerobot_tag.policies.tag_pi0 import TAGPI0Config, make_tag_pi0_pre_post_processors
    from lerobot_tag.policies.tag_pi0.modeling_tag_pi0 import TAGPI0Policy

    meta = LeRobotDatasetMetadata(f"local/bench_{root.name}", root=root)
    features = dataset_to_policy_features(meta.features)
    cfg = TAGPI0Config(
        model_size="tiny",
        device="cpu",
        chunk_size=10,
        n_action_steps=5,
        counterfactual_prob=prob,
        input_features={k: f for k, f in features.items() if f.type is not FeatureType.ACTION},
        output_features={k: f for k, f in features.items() if f.type is FeatureType.ACTION},
    )
    dataset = LeRobotDataset(meta.repo_id, root=root, delta_timestamps=resolve_delta_timestamps(cfg, meta))
    torch.manual_seed(0)
    policy = TAGPI0Policy(cfg)
    pre, _ = make_tag_pi0_pre_post_processors(cfg, dataset_stats=meta.stats, frames_root=str(root))
    loader = torch.utils.data.DataLoader(
        dataset, batch_size=batch_size, shuffle=True, num_workers=1, drop_last=True, persistent_workers=True
    )
    params = cfg.get_optimizer_preset().build(policy.parameters())
    return policy, pre, loader, params


def steps_per_second(training, steps: int, warmup: int = 5) -> float:
    policy, pre, loader, optimizer = training
    policy.train()
    it = iter(loader)
    t0 = None
    for i in range(warmup + steps):
        if i == warmup:
            t0 = time.perf_counter()
        try:
            batch = next(it)
        except StopIteration:
            it = iter(loader)
            batch = next(it)
        loss, _ = policy.forward(pre(batch))
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 10.0)
        optimizer.step()
        optimizer.zero_grad()
    return steps / (time.perf_counter() - t0)


def ms_per_sample(root: Path, samples: int = 200) -> float:
    """Loading alone (no worker, one thread): what the data side costs per training sample."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(f"local/bench_{root.name}", root=root, delta_timestamps={"action": [i / 25 for i in range(10)]})
    order = torch.randperm(len(ds), generator=torch.Generator().manual_seed(0))[:samples].tolist()
    ds[order[0]]
    t0 = time.perf_counter()
    for i in order:
        ds[i]
    return 1000 * (time.perf_counter() - t0) / len(order)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data-dir", default="outputs/bench_train_overhead")
    p.add_argument("--episodes", type=int, default=60)
    p.add_argument("--steps", type=int, default=40, help="timed steps per round and arm")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--batch-size", type=int, default=32)
    args = p.parse_args()
    torch.set_num_threads(max(1, torch.get_num_threads()))

    data = Path(args.data_dir)
    for kind, storage in STORAGE.items():
        record(data / kind, storage, episodes=args.episodes)
    load_ms = {kind: ms_per_sample(data / kind) for kind in STORAGE}
    trainings = {name: make_training(data / kind, prob, args.batch_size) for name, (kind, prob) in ARMS.items()}
    runs: dict[str, list[float]] = {name: [] for name in ARMS}
    for r in range(args.rounds):
        for name in ARMS:
            runs[name].append(steps_per_second(trainings[name], args.steps))
            print(f"round {r + 1}/{args.rounds} {name}: {runs[name][-1]:.2f} steps/s", flush=True)
    med = {name: statistics.median(v) for name, v in runs.items()}
    overhead = med["pi0"] / med["tag_pi0"] - 1.0
    print(
        f"\n| arm | dataset | loading ms/sample | steps/s (median of {args.rounds} x {args.steps}) | "
        "time per step vs pi0 |"
    )
    print("|---|---|---|---|---|")
    for name, (kind, prob) in ARMS.items():
        print(
            f"| {name} (prob {prob:g}) | {kind} | {load_ms[kind]:.2f} | {med[name]:.2f} | "
            f"{med['pi0'] / med[name]:.3f}x |"
        )
    features = {name: f"{100 * (med['pi0'] / med[name] - 1):+.1f}%" for name in ARMS if "feature" in name}
    print(
        f"\noverhead of tag_pi0 training: {100 * overhead:+.1f}% (goal: under 5%); with the stream as a "
        f"LeRobot feature: {features}"
    )
    print(
        json.dumps(
            {
                "benchmark": "train_overhead",
                "batch_size": args.batch_size,
                "steps_per_s": runs,
                "median_steps_per_s": med,
                "loading_ms_per_sample": load_ms,
                "overhead": overhead,
                "threads": torch.get_num_threads(),
            }
        )
    )


if __name__ == "__main__":
    main()
