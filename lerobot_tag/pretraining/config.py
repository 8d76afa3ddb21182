"""What a grounding pretraining is: its scenes, their seeds, the optimisation, and the seed ranges it must avoid.

Every scene of the pretraining is a ``tag_clutter`` reset seed at or above :data:`PRETRAIN_SEED_FLOOR`. The
experiment records demonstrations from ``record_seed`` (0) and evaluates from ``eval_seed`` (100000) upward,
a few hundred seeds at most; the pretraining's two ranges (training and held-out scenes) start at 50,000,000
and 51,000,000 by default, so no scene it learns from or is measured on is one the experiment trains or
evaluates a policy on. :meth:`PretrainSpec.check_disjoint` asserts that against the ranges a caller names
(the experiment names its own), and the floor against everything else.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field

from ..envs.settings import parse_setting

# Every pretraining scene seed is at or above this; recording and evaluation seeds stay below it.
PRETRAIN_SEED_FLOOR = 50_000_000
# gymnasium seeds environments with any non-negative int; the project keeps seeds in int32 (JSON, numpy).
MAX_SEED = 2**31 - 1
# The settings whose scenes the pretraining draws by default: the training setting and the evaluation's
# clutter, near-colour and look-alike scenes, so that every colour and size word of tag_clutter is grounded.
DEFAULT_SETTINGS = ("nominal", "d6", "near", "lookalike")
# Fields that change how a run is carried out, not what it computes: not part of the fingerprint.
_NOT_FINGERPRINTED = ("save_freq", "torch_threads")


@dataclass
class PretrainSpec:
    """The recipe of a grounding pretraining (the experiment's ``pretrain:`` sub-config)."""

    steps: int = 1800  # optimiser steps
    # Rows per step, two per scene: the scene's target named, and one of its distractors named (the negative).
    batch_size: int = 32
    lr: float = 3e-4  # the peak learning rate (AdamW), after a linear warm-up, then a cosine decay to 0
    warmup_steps: int = 100  # linear warm-up of the learning rate
    weight_decay: float = 0.01  # AdamW's (LeRobot's pi0 default)
    scenes: int = 2000  # training scenes, reset seeds seed .. seed + scenes - 1
    held_out_scenes: int = 200  # held-out scenes for the accuracy, reset seeds held_out_seed .. + held_out_scenes - 1
    # The settings the scenes come from, in turn (scene i is of settings[i % len(settings)]).
    settings: list[str] = field(default_factory=lambda: list(DEFAULT_SETTINGS))
    seed: int = 50_000_000  # the first training scene's reset seed (at least 50,000,000: disjoint from evaluation)
    held_out_seed: int = 51_000_000  # the first held-out scene's reset seed
    save_freq: int = 250  # a checkpoint of the pretraining (weights, optimiser, step) every this many steps
    init_seed: int = 0  # the torch seed the policy and the grounding head are built from
    torch_threads: int = 1  # torch.set_num_threads for the run (two threads on a shared 2-core machine were slower)

    def __post_init__(self):
        if self.steps < 1 or self.save_freq < 1 or self.warmup_steps < 0:
            raise ValueError("pretrain steps and save_freq must be at least 1, warmup_steps at least 0.")
        if self.batch_size < 2 or self.batch_size % 2:
            raise ValueError(f"pretrain batch_size={self.batch_size}: use an even number (two rows per scene).")
        if self.scenes < self.batch_size // 2 or self.held_out_scenes < 1:
            raise ValueError(
                f"pretrain scenes={self.scenes}, held_out_scenes={self.held_out_scenes}: use at least "
                f"batch_size / 2 = {self.batch_size // 2} training scenes and one held-out scene."
            )
        if not self.settings:
            raise ValueError("pretrain settings must name at least one setting.")
        for name in self.settings:
            if parse_setting(name).num_distractors < 1:
                raise ValueError(f"pretrain setting {name!r} has no distractor to name as the negative.")
        if self.lr <= 0 or self.torch_threads < 1:
            raise ValueError("pretrain lr must be positive and torch_threads at least 1.")
        self.check_disjoint({})

    @property
    def train_seeds(self) -> range:
        return range(self.seed, self.seed + self.scenes)

    @property
    def held_out_seeds(self) -> range:
        return range(self.held_out_seed, self.held_out_seed + self.held_out_scenes)

    def check_disjoint(self, reserved: dict[str, range]) -> None:
        """Raise unless the training and held-out scene seeds lie in [floor, 2^31), apart from each other and from
        every range of ``reserved`` (name -> reset seeds, e.g. the experiment's recording and evaluation)."""
        ours = {"training scenes": self.train_seeds, "held-out scenes": self.held_out_seeds}
        for name, seeds in ours.items():
            if seeds.start < PRETRAIN_SEED_FLOOR or seeds.stop - 1 > MAX_SEED:
                raise ValueError(
                    f"pretrain {name} use reset seeds {seeds.start}..{seeds.stop - 1}: keep them within "
                    f"[{PRETRAIN_SEED_FLOOR}, {MAX_SEED}] (recording and evaluation stay below {PRETRAIN_SEED_FLOOR})."
                )
        others = {**reserved, "held-out scenes": self.held_out_seeds}
        for name, seeds in others.items():
            if _overlap(self.train_seeds, seeds):
                raise ValueError(
                    f"pretrain training scenes {_span(self.train_seeds)} overlap the {name} {_span(seeds)}"
                )
        for name, seeds in reserved.items():
            if _overlap(self.held_out_seeds, seeds):
                raise ValueError(
                    f"pretrain held-out scenes {_span(self.held_out_seeds)} overlap the {name} {_span(seeds)}"
                )

    def fingerprint(self, policy_type: str, image_size: int) -> str:
        """The sha256 of what determines the pretrained weights (not how often they are saved, nor threads)."""
        recipe = {k: v for k, v in asdict(self).items() if k not in _NOT_FINGERPRINTED}
        text = json.dumps({"policy_type": policy_type, "image_size": image_size, **recipe}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _overlap(a: range, b: range) -> bool:
    return max(a.start, b.start) < min(a.stop, b.stop)


def _span(seeds: range) -> str:
    return f"(reset seeds {seeds.start}..{seeds.stop - 1})"
