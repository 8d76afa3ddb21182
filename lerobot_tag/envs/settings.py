"""Named evaluation settings of the tag_clutter envs (``nominal``, ``d6``, ``near``, ``lookalike+d6``, ...): a task,
a distractor count and a perturbation suite, and the env flags that make them. The experiment evaluates in
them and the attention tool rebuilds their scenes; both read them here, beside the envs they describe."""

from __future__ import annotations

from dataclasses import dataclass

from .tasks import COLORS, PALETTES, PERTURBATIONS, TARGET_COLORS, parse_task, plain_targets


@dataclass(frozen=True)
class Setting:
    """An evaluation scene distribution: a task, a distractor count and a perturbation suite."""

    name: str
    task: str = "reach"
    num_distractors: int = 3
    perturbation: str = "none"

    @property
    def description(self) -> str:
        """What the scenes hold, for a report: distractors, which words are named, the suite."""
        palette = parse_task(self.task)[1]
        if palette == "lookalike":
            scene = (
                f"{self.num_distractors} look-alike distractors (the target's colour in the other size, "
                f"then near colours); the instruction names a size and any of {len(COLORS)} colours"
            )
        elif palette == "near":
            targets = ", ".join(TARGET_COLORS)
            scene = (
                f"{self.num_distractors} distractors, the target's near colours first (e.g. red: orange, "
                f"pink); the target is {targets} (the training words)"
            )
        else:
            targets = ", ".join(plain_targets(self.num_distractors))
            scene = f"{self.num_distractors} distractors in distinct colours; the target is {targets}"
        suite = "" if self.perturbation == "none" else f", `{self.perturbation}` perturbation"
        return f"{self.task}: {scene}{suite}"

    def env_args(self, image_size: int) -> list[str]:
        return [
            "--env.type=tag_clutter",
            f"--env.task={self.task}",
            f"--env.num_distractors={self.num_distractors}",
            f"--env.perturbation={self.perturbation}",
            f"--env.image_size={image_size}",
        ]


def parse_setting(name: str) -> Setting:
    """``nominal`` | ``d<N>`` (N distractors) | ``near`` | ``lookalike`` | a perturbation suite
    (``camera``, ..., ``all``), optionally joined with ``+``: ``lookalike+d6``, ``noise+d6``."""
    task, n, perturbation = "reach", 3, "none"
    for part in name.split("+"):
        if part == "nominal":
            continue
        if part in PALETTES and part != "distinct":
            task = f"reach_{part}"
        elif part.startswith("d") and part[1:].isdigit():
            n = int(part[1:])
        elif part in PERTURBATIONS and part != "none":
            perturbation = part
        else:
            raise ValueError(
                f"Unknown setting part {part!r} in {name!r}; use nominal, d<N>, near, lookalike or one of "
                f"{[p for p in PERTURBATIONS if p != 'none']}, joined with '+'."
            )
    parse_task(task)
    return Setting(name=name, task=task, num_distractors=n, perturbation=perturbation)
