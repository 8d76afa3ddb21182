"""The names of the results layout, ``results/<run>/<setting>/<cell>.json``: what writes it (the experiment)
and what reads it (the pages, the attention tool) agree on them here."""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_POLICY_TYPE = "tag_pi0"


def cell_name(guidance_scale: float, uncond_mode: str | None, interval: str = "all") -> str:
    """``w1`` (no guidance, whatever the mode), ``w1.25_background``, ``w2_background_first_half``."""
    if guidance_scale == 1.0:
        return "w1"
    suffix = "" if interval == "all" else f"_{interval}"
    return f"w{guidance_scale:g}_{uncond_mode}{suffix}"


@dataclass(frozen=True)
class TrainRun:
    """One training run: a TAG policy type with ``counterfactual_prob`` (0: its base's plain training) and a
    seed. tag_pi0's runs keep their first names (``prob0.1_seed1``); other types are prefixed with theirs."""

    counterfactual_prob: float
    seed: int
    policy_type: str = DEFAULT_POLICY_TYPE

    @property
    def name(self) -> str:
        name = f"prob{self.counterfactual_prob:g}_seed{self.seed}"
        return name if self.policy_type == DEFAULT_POLICY_TYPE else f"{self.policy_type}_{name}"
