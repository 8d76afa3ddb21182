"""Grounding pretraining of the tiny VLMs: a base checkpoint per TAG policy type that reads its instruction.

The tiny bases (``model_size=tiny``) are trained from random weights, and most of their runs never learn to
read the instruction (experiment/sensitivity.py); the real bases start from a VLM pretrained to ground words
in images. This pretrains the tiny VLM of a type on that skill alone, on tag_clutter scenes with exact masks:
from the front image and an instruction naming one block ("go to the red block"), predict which image
patches that block covers, from the VLM's image tokens after they have attended to the text (the prefix run
exactly as the policy runs it). Each scene is shown twice, naming its target and naming one of its
distractors (the negative: the same image, another block's mask), so only reading the text solves it.

The result is a base checkpoint in LeRobot's format, the action expert as LeRobot initialises it, which
``lerobot-train --policy.path=<base>`` fine-tunes as it does ``lerobot/pi0_base``:

    python -m lerobot_tag.pretraining --policy_type=tag_pi0 --output_dir=checkpoints/grounded_bases/tag_pi0

``lerobot-tag-experiment``'s ``pretrain`` stage runs it for a config with ``base_checkpoint``, and its
``train`` stage then starts every run from that base. See docs/pretraining.md.
"""

from .config import PRETRAIN_SEED_FLOOR, PretrainSpec
from .run import RECORD, finished_record, pretrain

__all__ = ["PRETRAIN_SEED_FLOOR", "PretrainSpec", "RECORD", "finished_record", "pretrain"]
