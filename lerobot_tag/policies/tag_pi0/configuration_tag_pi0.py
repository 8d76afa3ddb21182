"""Configuration of ``tag_pi0``: LeRobot's pi0 plus Target-Agnostic Guidance.

Every field is a draccus field, so ``--policy.guidance_scale=1.5`` works in ``lerobot-train`` and
``lerobot-eval``. A plain ``pi0`` config converts with :meth:`TAGPI0Config.from_pi0_config`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from enum import Enum

from lerobot.configs import PolicyFeature, PreTrainedConfig
from lerobot.policies.pi0.configuration_pi0 import DEFAULT_IMAGE_SIZE, PI0Config

from ... import naming
from .model_sizes import FULL, KNOWN_MODEL_SIZES, MODEL_SIZES, ModelSize
from .tokenizer import TINY_TOKENIZER_NAME

PALIGEMMA_TOKENIZER = "google/paligemma-3b-pt-224"
PI0_DEFAULT_TOKENIZER_MAX_LENGTH = 48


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


@PreTrainedConfig.register_subclass("tag_pi0")
@dataclass
class TAGPI0Config(PI0Config):
    # Guidance scale w in v = v_uncond + w (v_cond - v_uncond). At w == 1 the uncond branch is skipped.
    guidance_scale: float = 1.25
    # One of UncondMode's values.
    uncond_mode: str = UncondMode.BACKGROUND.value
    # Training-time probability that a sample's guided cameras show their target-erased frames.
    counterfactual_prob: float = 0.1
    # Cameras replaced in the uncond branch and in training (bare names or full keys).
    # None: every camera whose name does not contain "wrist". Wrist cameras are never replaced.
    guided_cameras: list[str] | None = None
    # Background image file per camera, for robots whose observations carry no `<cam>_background`.
    background_images: dict[str, str] = field(default_factory=dict)
    # "full" is LeRobot's pi0 (PaliGemma 2B + 300M expert); "tiny" runs on a CPU.
    model_size: str = FULL
    # None: PaliGemma's tokenizer for the full size, the locally built word tokenizer otherwise.
    tokenizer_name: str | None = None

    def __post_init__(self):
        super().__post_init__()
        if not isinstance(self.guidance_scale, (int, float)) or not math.isfinite(self.guidance_scale):
            raise ValueError(f"guidance_scale must be a finite number, got {self.guidance_scale!r}")
        if self.guidance_scale < 0:
            raise ValueError(
                f"guidance_scale={self.guidance_scale} is negative; use w >= 0 (1 = plain pi0, the paper uses 1.25)."
            )
        modes = [m.value for m in UncondMode]
        if self.uncond_mode not in modes:
            raise ValueError(f"Unknown uncond_mode {self.uncond_mode!r}; choose one of {modes}.")
        if not 0.0 <= self.counterfactual_prob <= 1.0:
            raise ValueError(
                f"counterfactual_prob={self.counterfactual_prob} must be in [0, 1] (the paper uses 0.1)."
            )
        if self.model_size not in KNOWN_MODEL_SIZES:
            raise ValueError(f"Unknown model_size {self.model_size!r}; choose one of {list(KNOWN_MODEL_SIZES)}.")
        if self.guided_cameras is not None:
            wrist = [c for c in self.guided_cameras if naming.is_wrist_camera(c)]
            if wrist:
                raise ValueError(f"guided_cameras {wrist} are wrist cameras; TAG never replaces the wrist view.")
        for cam in self.background_images:
            if naming.is_wrist_camera(cam) or naming.is_counterfactual_key(cam):
                raise ValueError(f"background_images has key {cam!r}; keys must be guided (non-wrist) cameras.")
        size = self.size
        if size is not None:
            # A small size sets its own resolution and prompt length unless they were chosen explicitly.
            if tuple(self.image_resolution) == (DEFAULT_IMAGE_SIZE, DEFAULT_IMAGE_SIZE):
                self.image_resolution = size.image_resolution
            if self.tokenizer_max_length == PI0_DEFAULT_TOKENIZER_MAX_LENGTH:
                self.tokenizer_max_length = size.tokenizer_max_length
            if self.image_resolution[0] % size.vision.patch_size:
                raise ValueError(
                    f"image_resolution {self.image_resolution} is not a multiple of the patch size "
                    f"{size.vision.patch_size} of model_size={self.model_size}."
                )

    @property
    def size(self) -> ModelSize | None:
        """The small-model shapes, or None for LeRobot's full pi0."""
        return MODEL_SIZES.get(self.model_size)

    @property
    def uncond(self) -> UncondMode:
        return UncondMode(self.uncond_mode)

    @property
    def resolved_tokenizer_name(self) -> str:
        if self.tokenizer_name:
            return self.tokenizer_name
        return PALIGEMMA_TOKENIZER if self.size is None else TINY_TOKENIZER_NAME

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
                raise ValueError(
                    f"background_images names {unknown}, which are not guided cameras {guided}."
                )

    @classmethod
    def from_pi0_config(cls, config: PI0Config, **overrides) -> TAGPI0Config:
        """A tag_pi0 config with every pi0 field of ``config`` (for loading plain pi0 checkpoints)."""
        pi0_fields = {f.name for f in dataclasses.fields(PI0Config) if f.init}
        values = {name: getattr(config, name) for name in pi0_fields}
        values.update(overrides)
        return cls(**values)
