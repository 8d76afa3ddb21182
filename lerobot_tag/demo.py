"""The main job's demo: tag_pi0 with and without guidance on the built-in ``tag_clutter`` env.

Every step is one of the project's or LeRobot's own commands, run as a user would run them:

1. ``lerobot-tag-record``: scripted-expert demonstrations with exact counterfactual streams;
2. ``lerobot-train --policy.type=tag_pi0 --policy.model_size=tiny`` (skipped with ``--checkpoint``);
3. ``lerobot-eval`` once per guidance scale, on held-out seeds, with the env's background stream;

then a table of success, wrong-object and near-miss rates and the process score per guidance
scale, the rollout videos lerobot-eval wrote, and ``demo_attention.png``: the first evaluation
episode's camera and uncond images, the action tokens' attention in both branches and the guided and
unguided end-effector paths (:mod:`lerobot_tag.attention.episode`). Finished steps are kept: a rerun resumes.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from .envs.metrics import summarize
from .experiment.commands import BIN
from .experiment.commands import run_cli as run


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--output-dir", default="outputs/demo")
    p.add_argument("--checkpoint", default=None, help="a trained tag_pi0 pretrained_model folder: skip 1-2")
    p.add_argument("--task", default="reach")
    p.add_argument("--num-distractors", type=int, default=3)
    p.add_argument("--episodes", type=int, default=60, help="demonstrations to record")
    p.add_argument("--steps", type=int, default=600, help="training steps (the tiny model needs ~7000 to ground)")
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--scales", default="1.0,1.25", help="comma-separated guidance scales")
    p.add_argument("--uncond-mode", default="background")
    p.add_argument("--image-size", type=int, default=64)
    p.add_argument("--seed", type=int, default=100_000, help="first evaluation seed (recording uses 0..)")
    p.add_argument("--no-figure", action="store_true", help="skip demo_attention.png")
    args = p.parse_args(argv)

    out = Path(args.output_dir).resolve()
    env_opts = [
        f"--env.task={args.task}",
        f"--env.num_distractors={args.num_distractors}",
        f"--env.image_size={args.image_size}",
    ]
    ckpt = Path(args.checkpoint).resolve() if args.checkpoint else out / "train/checkpoints/last/pretrained_model"
    if args.checkpoint is None and not (ckpt / "model.safetensors").is_file():
        data = out / "data"
        if not (data / "meta" / "info.json").is_file():
            shutil.rmtree(data, ignore_errors=True)
            run(
                # Only the stream training reads: every stored video is decoded for every sample.
                [
                    str(BIN / "lerobot-tag-record"),
                    *env_opts,
                    "--counterfactual=false",
                    "--env.erased=true",
                    "--env.stream_cameras=[front]",
                    f"--num_episodes={args.episodes}",
                    f"--root={data}",
                    "--repo_id=local/tag_demo",
                ],
                out / "logs/record.log",
            )
        shutil.rmtree(out / "train", ignore_errors=True)
        run(
            [
                str(BIN / "lerobot-train"),
                "--policy.type=tag_pi0",
                "--policy.model_size=tiny",
                "--policy.device=cpu",
                "--policy.push_to_hub=false",
                "--policy.chunk_size=10",
                "--policy.n_action_steps=5",
                "--policy.scheduler_warmup_steps=100",
                "--policy.optimizer_lr=3e-4",
                f"--policy.scheduler_decay_steps={args.steps}",
                "--dataset.repo_id=local/tag_demo",
                f"--dataset.root={data}",
                f"--steps={args.steps}",
                f"--batch_size={args.batch_size}",
                f"--save_freq={args.steps}",
                "--log_freq=50",
                "--num_workers=1",
                "--wandb.enable=false",
                f"--output_dir={out / 'train'}",
            ],
            out / "logs/train.log",
        )

    rows = []
    for scale in [float(s) for s in args.scales.split(",")]:
        eval_dir = out / f"eval_w{scale:g}"
        metrics = eval_dir / "metrics.jsonl"
        if not (eval_dir / "eval_info.json").is_file():
            shutil.rmtree(eval_dir, ignore_errors=True)
            eval_dir.mkdir(parents=True)
            run(
                [
                    str(BIN / "lerobot-eval"),
                    f"--policy.path={ckpt}",
                    "--policy.device=cpu",
                    f"--policy.guidance_scale={scale}",
                    f"--policy.uncond_mode={args.uncond_mode}",
                    "--env.type=tag_clutter",
                    *env_opts,
                    "--env.background=true",
                    "--env.stream_cameras=[front]",
                    f"--env.metrics_path={metrics}",
                    f"--eval.n_episodes={args.eval_episodes}",
                    f"--eval.batch_size={args.eval_episodes}",
                    # one process: async envs spawn a renderer per env, far slower on a few cores
                    "--eval.use_async_envs=false",
                    f"--seed={args.seed}",
                    f"--output_dir={eval_dir}",
                ],
                out / f"logs/eval_w{scale:g}.log",
            )
        summary = summarize(str(metrics))
        videos = sorted((eval_dir / "videos").rglob("*.mp4"))
        rows.append({"guidance_scale": scale, **summary, "video": str(videos[0]) if videos else None})

    print(f"\ntag_pi0 on tag_clutter/{args.task} ({args.num_distractors} distractors), checkpoint {ckpt}")
    print(f"{'w':>6} {'success %':>10} {'wrong obj %':>12} {'near miss %':>12} {'process':>8} {'episodes':>9}")
    for r in rows:
        print(
            f"{r['guidance_scale']:>6g} {r['pc_is_success']:>10.1f} {r['pc_wrong_object']:>12.1f} "
            f"{r['pc_near_miss']:>12.1f} {r['avg_process_score']:>8.2f} {r['n_episodes']:>9d}"
        )
    if args.checkpoint is None:
        print(
            f"(trained here for {args.steps} steps only; the tiny model needs ~7000 steps at batch 32 "
            "to ground the instruction: pass --checkpoint to evaluate a trained one)"
        )
    if rows and rows[0]["video"]:
        print(f"rollout video: {rows[0]['video']}")
    (out / "demo_results.json").write_text(json.dumps(rows, indent=2))
    print(f"results: {out / 'demo_results.json'}")
    if not args.no_figure:
        attention_figure(args, ckpt, out / "demo_attention.png")


def attention_figure(args: argparse.Namespace, ckpt: Path, path: Path) -> None:
    """The first evaluation episode's attention and end-effector paths (a few seconds; needs matplotlib)."""
    try:
        import matplotlib  # noqa: F401  (the experiment extra, which scripts/setup.sh installs)
    except ImportError:
        print("attention figure skipped: matplotlib is missing (pip install -e '.[experiment]')")
        return
    from .attention.episode import demo_attention

    guided = [float(s) for s in args.scales.split(",") if float(s) != 1.0]
    demo_attention(
        ckpt,
        args.task,
        args.num_distractors,
        args.image_size,
        args.seed,
        guided[0] if guided else 1.25,
        args.uncond_mode,
        path,
    )
    print(f"attention figure: {path}")


if __name__ == "__main__":
    main()
