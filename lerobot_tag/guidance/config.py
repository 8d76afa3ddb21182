"""The TAG fields every guided policy config carries, and their validation.

``TAGConfigMixin`` is a dataclass mixed in *before* a LeRobot policy config
(``class TAGPI0Config(TAGConfigMixin, PI0Config)``), so every field is a draccus field of the
policy (``--policy.guidance_scale=1.5``) and the base config's own fields and checks stay as they
are. A policy supplies its model sizes (``tag_model_sizes``) and applies a small size's defaults
in its own ``__post_init__``: the fields a size sets default to None there (the size's value), so that an
explicit value, even the base policy's default, is always kept (:func:`fill_size_defaults`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, ClassVar

from lerobot.configs import PolicyFeature

from .. import naming
from .guiders import CFGConfig, GuiderConfig

FULL = "full"


class UncondMode(str, Enum):
    """How the target-agnostic image of a guided camera is made at inference."""

    BACKGROUND = "background"  # static per-episode background (``<cam>_background`` or a file)
    BLACK = "black"  # a black image
    ERASE = "erase"  # the per-frame target-erased image (``<cam>_erased``)
    GRAY_MASK = "gray_mask"  # current frame, target region filled with gray (``<cam>_target_mask``)
    BLACK_MASK = "black_mask"  # current frame, target region filled with black

    @property
    def is_static(self) -> bool:
        """Static images are embedded once per episode and cached."""
        return self in (UncondMode.BACKGROUND, UncondMode.BLACK)


def check_uncond_mode(value: str) -> UncondMode:
    """The mode named ``value``, or a ValueError listing the valid ones."""
    modes = [m.value for m in UncondMode]
    if value not in modes:
        raise ValueError(f"Unknown uncond_mode {value!r}; choose one of {modes}.")
    return UncondMode(value)


def fill_size_defaults(config, values: Mapping[str, Any]) -> None:
    """Set each field of ``values`` that is still None (not chosen) to the model size's value.

    None, not the base policy's default, marks "not chosen": a small size cannot tell an explicit
    ``--policy.image_resolution=[224,224]`` from pi0's default 224, and would silently replace it.
    """
    for name, value in values.items():
        if getattr(config, name) is None:
            setattr(config, name, value)


def base_defaults(base_config: type, names: tuple[str, ...]) -> dict[str, Any]:
    """The base policy config's defaults of ``names`` (the full size's values)."""
    return {f.name: f.default for f in dataclasses.fields(base_config) if f.name in names}


@dataclass
class TAGConfigMixin:
    """Guidance and calibration settings shared by ``tag_pi0``, ``tag_pi05`` and ``tag_smolvla``."""

    # Guidance scale w in v = v_uncond + w (v_cond - v_uncond). At w == 1 the uncond branch is skipped.
    guidance_scale: float = 1.25
    # [t_lo, t_hi] in flow time (integrated from t = 1 to 0): guide the Euler steps whose start time t has
    # t_lo < t <= t_hi, plain cond velocity elsewhere (the uncond branch is not computed there). The same
    # steps as diffusers' guiders with start = 1 - t_hi, stop = 1 - t_lo. None: every step (the paper).
    guidance_interval: list[float] | None = None
    # One of UncondMode's values.
    uncond_mode: str = UncondMode.BACKGROUND.value
    # Training-time probability that a sample's guided cameras show their target-erased frames.
    counterfactual_prob: float = 0.1
    # Cameras replaced in the uncond branch and in training (bare names or full keys).
    # None: every camera whose name does not contain "wrist". Wrist cameras are never replaced.
    guided_cameras: list[str] | None = None
    # Background image file per camera, for robots whose observations carry no `<cam>_background`.
    background_images: dict[str, str] = field(default_factory=dict)
    # "full" is the LeRobot policy's own size; the small sizes run on a CPU.
    model_size: str = FULL
    # None: the base policy's hub tokenizer for the full size, a locally built word tokenizer otherwise.
    tokenizer_name: str | None = None
    # The rule that combines the two velocities of a guided step (--policy.guider.type=cfg|apg|cfg_zero_star and
    # its fields, e.g. --policy.guider.eta=0.5); the default is TAG's rule. See lerobot_tag/guidance/guiders.py.
    guider: GuiderConfig = field(default_factory=CFGConfig)

    # The model sizes this policy type knows besides "full" (set by each policy config).
    tag_model_sizes: ClassVar[tuple[str, ...]] = ()
    # The base config class whose checkpoints this TAG type also loads (e.g. PI0Config), and its type name.
    tag_base_config: ClassVar[type]
    tag_base_type: ClassVar[str]
    # The base config's field that holds the number of Euler denoising steps.
    tag_steps_field: ClassVar[str] = "num_inference_steps"

    def __post_init__(self):
        try:
            super().__post_init__()
            self.validate_tag_fields()
        except ValueError as e:
            # LeRobot's CLI parser (draccus) replaces this with "Couldn't instantiate class ... using the given
            # arguments", and a checkpoint's config.json with a ParsingError whose reason is only in the chained
            # cause: say the reason where the user sees it.
            logging.getLogger(__name__).error("invalid %s: %s", type(self).__name__, e)
            raise

    def validate_tag_fields(self) -> None:
        """Clear errors for bad TAG settings (also called for a setting changed on a live policy)."""
        w = self.guidance_scale
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w):
            raise ValueError(f"guidance_scale must be a finite number, got {w!r}")
        if w < 0:
            raise ValueError(f"guidance_scale={w} is negative; use w >= 0 (1 = the plain policy, the paper uses 1.25).")
        check_uncond_mode(self.uncond_mode)
        if not isinstance(self.guider, GuiderConfig):
            raise ValueError(f"guider={self.guider!r}: use --policy.guider.type=cfg|apg|cfg_zero_star.")
        self.guider.validate()
        interval = self.guidance_interval
        if interval is not None and (
            len(interval) != 2
            or not all(isinstance(t, (int, float)) and 0.0 <= t <= 1.0 for t in interval)
            or interval[0] > interval[1]
        ):
            raise ValueError(
                f"guidance_interval={interval!r} must be [t_lo, t_hi] with 0 <= t_lo <= t_hi <= 1 (flow time, "
                "1 = noise), e.g. --policy.guidance_interval=[0.5,1.0] to guide the first half of the steps."
            )
        if not 0.0 <= self.counterfactual_prob <= 1.0:
            raise ValueError(f"counterfactual_prob={self.counterfactual_prob} must be in [0, 1] (the paper uses 0.1).")
        known = (FULL, *self.tag_model_sizes)
        if self.model_size not in known:
            raise ValueError(f"Unknown model_size {self.model_size!r}; choose one of {list(known)}.")
        if self.guided_cameras is not None:
            wrist = [c for c in self.guided_cameras if naming.is_wrist_camera(c)]
            if wrist:
                raise ValueError(f"guided_cameras {wrist} are wrist cameras; TAG never replaces the wrist view.")
        for cam in self.background_images:
            if naming.is_wrist_camera(cam) or naming.is_counterfactual_key(cam):
                raise ValueError(f"background_images has key {cam!r}; keys must be guided (non-wrist) cameras.")

    @property
    def is_full_size(self) -> bool:
        return self.model_size == FULL

    @property
    def denoising_steps(self) -> int:
        return getattr(self, self.tag_steps_field)

    def guided_steps(self, num_steps: int | None = None) -> list[bool]:
        """Per Euler step, whether it is guided: its start time t = 1 - step / num_steps lies in the interval."""
        num_steps = num_steps or self.denoising_steps
        if self.guidance_interval is None:
            return [True] * num_steps
        lo, hi = self.guidance_interval
        eps = 1e-9  # t is a multiple of 1 / num_steps; keep boundaries exact despite float rounding
        return [lo + eps < (num_steps - step) / num_steps <= hi + eps for step in range(num_steps)]

    @property
    def guides(self) -> bool:
        """Whether guidance changes anything: w != 1 and at least one step inside the interval."""
        return self.guidance_scale != 1.0 and any(self.guided_steps())

    @property
    def uncond(self) -> UncondMode:
        return check_uncond_mode(self.uncond_mode)

    @property
    def image_features(self) -> dict[str, PolicyFeature]:
        """Model cameras only: counterfactual streams are inputs of the guidance, never cameras."""
        return {k: v for k, v in super().image_features.items() if not naming.is_counterfactual_key(k)}

    @property
    def guided_camera_keys(self) -> list[str]:
        """Full keys of the guided cameras among the model cameras."""
        return naming.resolve_guided_cameras(self.guided_cameras, self.image_features)

    def validate_features(self) -> None:
        """Drop counterfactual streams from the inputs, then check the guided cameras.

        The streams reach the swap step and the uncond branch straight from the batch; listed as
        inputs they would make LeRobot's visual-feature check fail whenever the eval env provides
        other streams than the training dataset had (e.g. ``_background`` vs ``_erased``).
        """
        self.input_features = {k: v for k, v in self.input_features.items() if not naming.is_counterfactual_key(k)}
        super().validate_features()
        if self.image_features:
            guided = self.guided_camera_keys  # raises a clear error on an unknown camera
            unknown = [c for c in self.background_images if naming.camera_key(c) not in guided]
            if unknown:
                raise ValueError(f"background_images names {unknown}, which are not guided cameras {guided}.")

    @classmethod
    def from_base_config(cls, config, **overrides):
        """A TAG config with every field of a plain base config (for loading e.g. ``lerobot/pi0_base``)."""
        base_fields = {f.name for f in dataclasses.fields(cls.tag_base_config) if f.init}
        values = {name: getattr(config, name) for name in base_fields}
        values.update(overrides)
        return cls(**values)
