"""``lerobot-tag-attention``: where a TAG policy's action tokens look, on tag_clutter scenes.

    lerobot-tag-attention --policy_path=checkpoints/tag_pi0_tiny_reach --settings='[d6,near]' --num_scenes=100 \
        --torch_threads=1

For each setting and held-out reset seed (from ``first_seed``, the experiment's ``eval_seed``, so the
scenes are the first observations of the experiment's evaluation episodes), the first chunk is sampled
plain (w = 1) and guided, with the same noise, and the attention of the action tokens on the guided
camera's patches is turned into the target's and the distractors' attention shares
(:mod:`lerobot_tag.attention.analysis`). Each scene writes ``<output_dir>/<setting>/seed<seed>.json``
(and ``.npz``: its images and masks, for figures) atomically, and a rerun skips finished scenes;
``run.json`` holds the settings and provenance, and a rerun with other settings is refused. The first
``num_figures`` scenes of each setting also get a figure (``seed<seed>.png``).
"""

import json
import logging
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from lerobot.configs import parser

from ..atomic import write_atomic
from ..cli_help import doc_summary, print_help_if_asked
from .provenance import provenance

USAGE = "%(prog)s --policy_path=CHECKPOINT [--settings='[d6,near]'] [--num_scenes=100] [--option=value ...]"
# The settings that change a scene's numbers: a rerun into the same output_dir must keep them.
IDENTITY = (
    "policy_sha256",
    "image_size",
    "camera",
    "guidance_scale",
    "uncond_mode",
    "noise_seed",
    "patch_min_fraction",
    "num_inference_steps",
)


@dataclass
class AttentionConfig:
    policy_path: str = "checkpoints/tag_pi0_tiny_reach"  # a TAG checkpoint folder (its pretrained_model)
    # Experiment setting names (lerobot_tag.envs.settings.parse_setting): d6, near, lookalike+d6, nominal...
    settings: list[str] = field(default_factory=lambda: ["d6", "near"])
    first_seed: int = 100_000  # the experiment's eval_seed: episodes lerobot-eval --seed=100000 runs
    num_scenes: int = 100  # scenes per setting: reset seeds first_seed .. first_seed + num_scenes - 1
    seeds: list[int] | None = None  # explicit reset seeds instead of first_seed .. first_seed + num_scenes - 1
    image_size: int = 64  # camera image side the scenes are rendered at (the checkpoint's training size)
    camera: str = "front"  # the guided camera whose patches are measured
    guidance_scale: float = 1.25  # the guided chunk's scale w (compared with w = 1; 1 itself is refused)
    uncond_mode: str = "background"  # the guided chunk's uncond image: background, black, erase, gray_mask, black_mask
    noise_seed: int = 0  # the chunk's noise is seeded with noise_seed + reset seed (same for w = 1 and guided)
    patch_min_fraction: float = 0.0  # a patch is an object's if more than this fraction of its pixels are the object's
    num_figures: int = 1  # the first scenes of each setting that also get a figure (seed<seed>.png)
    batch_size: int = 10  # scenes per policy call (one JSON per scene all the same)
    # The experiment run the checkpoint is (prob0.1_seed1, ...), for the report's join with its cells (only
    # cells that record this checkpoint's sha256 are joined); None: found from that sha256.
    experiment_run: str | None = None
    output_dir: str = "outputs/attention/tag_pi0_tiny_reach"  # one JSON (+ .npz) per scene, and run.json
    device: str = "cpu"  # torch device the policy runs on (cpu, cuda, ...)
    # torch intra-op threads (None: torch's default). 1 suits the tiny model on a shared CPU: its ops are too
    # small to gain from more, and beside other busy processes OpenMP's synchronisation slows each one ~50x
    # (200 scenes: 5 min 44 s with 2 threads, 24 s with 1, on this project's 2-core VM under load).
    torch_threads: int | None = None

    def __post_init__(self) -> None:
        if self.num_scenes < 1 and not self.seeds:
            raise ValueError(f"num_scenes={self.num_scenes} must be at least 1.")
        if self.batch_size < 1:
            raise ValueError(f"batch_size={self.batch_size} must be at least 1.")
        if self.guidance_scale == 1.0:
            raise ValueError("guidance_scale=1 has no uncond branch; pick the guided scale to compare (e.g. 1.25).")

    @property
    def scene_seeds(self) -> list[int]:
        return list(self.seeds) if self.seeds else list(range(self.first_seed, self.first_seed + self.num_scenes))


def write_json(path: Path, obj) -> None:
    write_atomic(path, (json.dumps(obj, indent=1) + "\n").encode())


def save_images(path: Path, images: dict) -> None:
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **images)
    write_atomic(path, buf.getvalue())


def load_images(path: Path) -> dict:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _check_run(out: Path, run: dict, work_left: bool) -> None:
    """Refuse a folder that holds a run with other settings; (re)write ``run.json`` only when scenes are to be
    analysed, so that a finished folder keeps the provenance of the run that made it."""
    path = out / "run.json"
    if path.is_file():
        old = json.loads(path.read_text())
        diff = {k: (old.get(k), run[k]) for k in IDENTITY if old.get(k) != run[k]}
        if diff:
            raise ValueError(f"{out} holds a run with other settings {diff} (was, now); pass another --output_dir.")
        if not work_left:
            return
    write_json(path, run)


def run_attention(cfg: AttentionConfig) -> Path:
    """Analyse every (setting, seed) scene not yet done; returns the output folder."""
    from lerobot.policies.factory import make_pre_post_processors

    import lerobot_tag  # noqa: F401  (registers the policy types)

    from ..guidance.config import check_uncond_mode
    from .analysis import analyze_scenes, scene_images
    from .scene import SceneMaker

    check_uncond_mode(cfg.uncond_mode)
    if cfg.torch_threads:
        import torch

        torch.set_num_threads(cfg.torch_threads)
    policy_cls = _policy_class(cfg.policy_path)
    policy = policy_cls.from_pretrained(cfg.policy_path)
    policy.config.device = cfg.device
    policy.to(cfg.device).eval()
    pre, _ = make_pre_post_processors(
        policy.config,
        pretrained_path=cfg.policy_path,
        preprocessor_overrides={"device_processor": {"device": cfg.device}},
    )
    out = Path(cfg.output_dir)
    run = {
        **asdict(cfg),
        **provenance(Path(cfg.policy_path)),
        "num_inference_steps": policy.model.tag_num_steps(),
        "policy_type": policy.name,
    }
    todo = {s: [seed for seed in cfg.scene_seeds if not (out / s / f"seed{seed}.json").is_file()] for s in cfg.settings}
    _check_run(out, run, any(todo.values()))
    figures = set(cfg.scene_seeds[: cfg.num_figures])
    with tqdm(total=sum(map(len, todo.values())), desc="attention", unit="scene") as bar:
        for setting, seeds in todo.items():
            if not seeds:
                continue
            with SceneMaker(setting, cfg.image_size, cfg.camera) as maker:
                for start in range(0, len(seeds), cfg.batch_size):
                    scenes = [maker.scene(seed) for seed in seeds[start : start + cfg.batch_size]]
                    results = analyze_scenes(
                        policy,
                        pre,
                        scenes,
                        cfg.guidance_scale,
                        cfg.uncond_mode,
                        cfg.camera,
                        cfg.patch_min_fraction,
                        cfg.noise_seed,
                    )
                    for scene, result in zip(scenes, results, strict=True):
                        images = scene_images(policy, scene, cfg.uncond_mode, cfg.camera)
                        _write_scene(out / setting, result, images, scene.reset_seed in figures, cfg.uncond_mode)
                    bar.update(len(scenes))
    return out


def _write_scene(folder: Path, result: dict, images: dict, figure: bool, uncond_mode: str) -> None:
    from .figure import scenes_figure

    seed = result["reset_seed"]
    save_images(folder / f"seed{seed}.npz", images)
    if figure:
        scenes_figure([(result, images)], folder / f"seed{seed}.png", uncond_label=uncond_mode)
    write_json(folder / f"seed{seed}.json", result)  # last: its presence marks the scene done


def _policy_class(policy_path: str):
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class

    return get_policy_class(PreTrainedConfig.from_pretrained(policy_path).type)


# No ``from __future__ import annotations`` in this module: parser.wrap reads the real annotation.
@parser.wrap()
def attention_cli(cfg: AttentionConfig) -> None:
    out = run_attention(cfg)
    done = sum(len(list((out / s).glob("seed*.json"))) for s in cfg.settings)
    print(
        f"attention of {cfg.policy_path}: {done} scenes in {out}\n"
        f"report: python -m lerobot_tag.attention.report {out}  (writes {out / 'report' / 'attention.md'})"
    )


def main() -> None:
    if print_help_if_asked(
        AttentionConfig,
        "lerobot-tag-attention",
        sys.argv[1:],
        USAGE,
        doc_summary(__doc__),
        "Full guide: docs/attention.md.",
    ):
        return
    logging.basicConfig(level=logging.INFO)
    attention_cli()


if __name__ == "__main__":
    main()
