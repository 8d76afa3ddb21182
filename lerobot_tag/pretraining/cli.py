"""``python -m lerobot_tag.pretraining``: the grounding pretraining of one TAG policy type's tiny VLM.

    python -m lerobot_tag.pretraining --policy_type=tag_pi0 --output_dir=checkpoints/grounded_bases/tag_pi0 \
        --scenes=2000 --held_out_scenes=200 --steps=1800

Renders (and caches under ``scenes_dir``) the training and held-out scenes, pretrains with a checkpoint of
the run in ``work_dir`` every ``save_freq`` steps (a rerun resumes from it), then writes the base checkpoint
to ``output_dir`` with ``pretraining.json`` (seeds, steps, held-out accuracy, sha256, software). A finished
base of the same recipe is kept and its accuracy printed again.
"""

import json
import logging
import sys
from dataclasses import dataclass
from pathlib import Path

from lerobot.configs import parser

from ..cli_help import doc_summary, print_help_if_asked
from .config import PretrainSpec
from .run import pretrain

USAGE = "%(prog)s --policy_type=tag_pi0 --output_dir=BASE [--scenes=2000] [--steps=1800] [--option=value ...]"


@dataclass
class PretrainConfig(PretrainSpec):
    policy_type: str = "tag_pi0"  # the TAG policy type whose tiny VLM is pretrained (tag_pi0, tag_pi05, tag_smolvla)
    output_dir: str = "outputs/pretrain/bases/tag_pi0"  # the base checkpoint folder written at the end
    work_dir: str = ""  # the pretraining's own checkpoint (state.pt); empty: outputs/pretrain/<policy_type>
    scenes_dir: str = "outputs/pretrain/scenes"  # the rendered scenes' cache, shared by every type
    image_size: int = 64  # camera image side, in pixels (the experiment's)

    def __post_init__(self):
        super().__post_init__()
        from .. import registry

        registry.get(self.policy_type)  # an unknown type is refused before anything renders
        if not self.work_dir:
            self.work_dir = f"outputs/pretrain/{self.policy_type}"


@parser.wrap()
def pretrain_cli(cfg: PretrainConfig) -> None:
    spec = PretrainSpec(**{k: getattr(cfg, k) for k in PretrainSpec.__dataclass_fields__})
    out, work, scenes = Path(cfg.output_dir), Path(cfg.work_dir), Path(cfg.scenes_dir)
    record = pretrain(cfg.policy_type, spec, out, work, scenes, cfg.image_size)
    held = record["held_out"]
    print(f"\n{cfg.policy_type} base at {cfg.output_dir} ({record['steps']} steps, {record['minutes']} min)")
    print("| named object | rows | top-patch hit | IoU at 0.5 | chance |\n|---|---|---|---|---|")
    for group in ("target", "distractor"):
        g = held[group]
        print(f"| {group} | {g['rows']} | {g['top_patch_hit']:.3f} | {g['iou']:.3f} | {g['chance']:.3f} |")
    print(json.dumps({k: record[k] for k in ("policy_type", "model_sha256", "steps", "minutes", "held_out")}))


def main() -> None:
    if print_help_if_asked(
        PretrainConfig,
        "python -m lerobot_tag.pretraining",
        sys.argv[1:],
        USAGE,
        doc_summary(__doc__),
        "Full guide: docs/pretraining.md.",
    ):
        return
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    pretrain_cli()


if __name__ == "__main__":
    main()
