"""The TAG policy contract: every hook a TAG type provides, and nothing the core reaches around.

A TAG type is three classes over a LeRobot flow-matching policy (see docs/policy.md, "A fourth
flow-matching policy"):

- its model module mixes in :class:`~.sampler.GuidedSamplerMixin`, which is a :class:`TAGModelAdapter`:
  the guided Euler loop calls only the model hooks below and the LeRobot base members of
  :data:`MODEL_BASE_MEMBERS`;
- its policy mixes in :class:`~.policy.TAGPolicyMixin`, which is a :class:`TAGPolicyAdapter`: uncond
  embeddings, the w == 1 shortcut, the swap guard and strict loading call only the policy hooks below
  and the base members of :data:`POLICY_BASE_MEMBERS`;
- its :class:`AttentionLayout` (from :meth:`TAGPolicyAdapter.tag_attention_layout`) is all that
  ``lerobot-tag-attention`` knows of the model.

The hooks are the abstract methods and the documented defaults of these classes; :func:`interface_hooks`
lists them by group (docs/policy.md is checked against it).
"""

from __future__ import annotations

import abc
import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from torch import Tensor, nn

# What the guided sampler calls on the LeRobot base model, besides the hooks (pi0's, pi05's and
# SmolVLA's model modules all have them): ``sample_noise(shape, device)``, the ``rtc_processor`` the base
# policy passes in, ``_rtc_enabled()``, and ``config`` (``chunk_size``, ``max_action_dim``, the TAG fields).
MODEL_BASE_MEMBERS: tuple[str, ...] = ("sample_noise", "rtc_processor", "_rtc_enabled", "config")

# What the policy mixin calls on the LeRobot base policy: its constructor (which builds the model by the
# name of its model class, see :mod:`.construction`), ``predict_action_chunk`` (the plain chunk at w == 1),
# ``forward`` (the training loss), ``reset``, ``generate_model_card``; and, only through the defaults of
# the hooks below, pi0's ``_preprocess_images`` and ``prepare_state``.
POLICY_BASE_MEMBERS: tuple[str, ...] = (
    "__init__",
    "predict_action_chunk",
    "forward",
    "reset",
    "generate_model_card",
)


class TAGModelAdapter(abc.ABC):
    """The model side: how images become embeddings, the prefix is run once at 2B, and one velocity is taken.

    Mixed into the LeRobot model module (``PI0Pytorch``, ``VLAFlowMatching``, ...) through
    :class:`~.sampler.GuidedSamplerMixin`.
    """

    @abc.abstractmethod
    def embed_images(self, images: list[Tensor]) -> list[Tensor]:
        """One embedding (B, tokens, width) per preprocessed camera image, exactly as the base prefix uses it
        (scaled as the base scales it), so that a cached or shared embedding gives the base's prefix."""

    @abc.abstractmethod
    def tag_prefix_cache(self, img_embs: list[Tensor], img_masks: list[Tensor], inputs: dict[str, Tensor]) -> Any:
        """The prefix built from embeddings (and the per-sample ``inputs``: tokens, masks, state) and run
        once, at 2B; returns whatever :meth:`tag_denoise` reads (pad masks, KV cache, state)."""

    @abc.abstractmethod
    def tag_denoise(self, prefix: Any, x_t: Tensor, timestep: Tensor) -> Tensor:
        """One velocity evaluation on a prefix of :meth:`tag_prefix_cache`, leaving it reusable for the next
        step (the base's own reuse rule: pi0 and pi05 clone the KV cache, SmolVLA crops it back)."""

    @abc.abstractmethod
    def tag_cond_prefix(self, prefix: Any, bsize: int) -> Any:
        """The cond half (first ``bsize`` rows) of a 2B prefix, for the steps outside the guidance interval;
        a cache of its own where :meth:`tag_denoise` changes a cache in place."""

    def tag_num_steps(self) -> int:
        """The number of Euler steps (default: the config's ``denoising_steps``, its ``tag_steps_field``)."""
        return self.config.denoising_steps

    def tag_prefix_hidden(self, img_embs: list[Tensor], img_masks: list[Tensor], inputs: dict[str, Tensor]) -> Tensor:
        """The VLM's output hidden states over the prefix (B, prefix length, width), run as
        :meth:`tag_prefix_cache` runs it: what the grounding pretraining reads at the image tokens
        (:mod:`lerobot_tag.pretraining`). Optional: a type without it cannot be pretrained."""
        raise NotImplementedError(f"{type(self).__name__} provides no tag_prefix_hidden (the grounding pretraining's).")

    def tag_vlm(self) -> nn.Module:
        """The VLM (vision tower, projector or connector, text model): what the grounding pretraining trains.
        Optional, as :meth:`tag_prefix_hidden`."""
        raise NotImplementedError(f"{type(self).__name__} provides no tag_vlm (the grounding pretraining's).")


class AttentionLayout(abc.ABC):
    """What ``lerobot-tag-attention`` needs of a TAG type: where its action tokens' attention is, and which
    attention keys are which camera's image patches. The sampling itself must stay untouched."""

    @abc.abstractmethod
    def recording(self, policy, record: Callable[[int, Tensor], None]) -> contextlib.AbstractContextManager:
        """A context inside which every expert attention call of a denoising step calls
        ``record(layer, probs)`` with the action-token rows' probabilities (B, heads, actions, keys), each
        row a distribution over all keys of that call; the model's outputs are those of a plain call."""

    @abc.abstractmethod
    def num_layers(self, policy) -> int:
        """The number of expert layers whose attention :meth:`recording` reports per denoising step."""

    @abc.abstractmethod
    def keys(self, policy, batch: dict[str, Tensor]) -> KeyLayout:
        """Which key columns are each camera's patch tokens, the patch grid and the model's image size."""

    @abc.abstractmethod
    def to_model_frame(self, policy, masks: Tensor) -> Tensor:
        """Camera-sized masks (N, H, W) as the model sees the image: (N, *resolution), bool (the base's own
        resize, nearest, so that a mask stays a mask)."""


@dataclass(frozen=True)
class KeyLayout:
    """Which attention keys are a camera's image patches, and the patch grid they come from."""

    cameras: dict[str, slice]  # full camera key -> its patch tokens among the keys
    grid: tuple[int, int]  # patch rows, patch columns (row-major token order)
    resolution: tuple[int, int]  # the model's image size (H, W), after its resize-with-pad

    @property
    def num_patches(self) -> int:
        return self.grid[0] * self.grid[1]


class TAGPolicyAdapter(abc.ABC):
    """The policy side: which model module to build, and how a batch becomes the model's inputs and outputs.

    Mixed into the LeRobot policy through :class:`~.policy.TAGPolicyMixin` (which goes *before* the base
    policy: ``class TAGPI0Policy(TAGPolicyMixin, PI0Policy)``).
    """

    # The TAG model module class (a GuidedSamplerMixin subclass of the base's model class). LeRobot's own
    # constructor builds it in place of the base's model class (see :mod:`.construction`).
    tag_model_class: ClassVar[type[nn.Module]]

    # Whether the model reads the state as its own input (pi0: an expert token, SmolVLA: a prefix token)
    # rather than from the prompt tokens (pi05 writes it into the prompt).
    tag_state_input: ClassVar[bool] = True

    def _tag_preprocess_images(self, batch: dict[str, Tensor]) -> tuple[list[Tensor], list[Tensor]]:
        """The base policy's own image preprocessing: images and masks in ``image_features`` order, the
        cameras present in ``batch`` first (default: pi0's and pi05's ``_preprocess_images``)."""
        return self._preprocess_images(batch)

    def _tag_prefix_inputs(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        """The per-sample inputs besides images that both branches share (default: language tokens and
        masks, and the base's ``prepare_state`` when :attr:`tag_state_input`)."""
        from lerobot.utils.constants import OBS_LANGUAGE_ATTENTION_MASK, OBS_LANGUAGE_TOKENS

        inputs = {"tokens": batch[OBS_LANGUAGE_TOKENS], "masks": batch[OBS_LANGUAGE_ATTENTION_MASK]}
        if self.tag_state_input:
            inputs["state"] = self.prepare_state(batch)
        return inputs

    def _tag_finish_actions(self, actions: Tensor) -> Tensor:
        """The base policy's post-processing of a sampled chunk (default: unpadding to the action dim)."""
        from lerobot.utils.constants import ACTION

        return actions[:, :, : self.config.output_features[ACTION].shape[0]]

    def _tag_fix_state_dict(self, state_dict: dict[str, Tensor]) -> dict[str, Tensor]:
        """A checkpoint's keys as this module names them (the base policy's own key fixes; default: none)."""
        return state_dict

    def tag_attention_layout(self) -> AttentionLayout:
        """The attention layout ``lerobot-tag-attention`` reads (a type without one cannot be measured)."""
        raise NotImplementedError(
            f"{type(self).__name__} provides no attention layout, which lerobot-tag-attention needs: implement "
            "tag_attention_layout() (lerobot_tag.guidance.adapter.AttentionLayout)."
        )


def _hooks(cls: type) -> tuple[str, ...]:
    """The methods a class of this module defines, and its ``tag_`` attributes (declared or set)."""
    defined = [n for n, v in vars(cls).items() if not n.startswith("_abc") and (callable(v) or n.startswith("tag_"))]
    declared = [n for n in vars(cls).get("__annotations__", {}) if n not in defined]
    return tuple(n for n in [*defined, *declared] if not n.startswith("__"))


def interface_hooks() -> dict[str, tuple[str, ...]]:
    """Every hook of the contract, by group: ``model`` and ``policy`` (what a type provides, or may),
    ``attention`` (its layout's methods), and the LeRobot ``model_base`` / ``policy_base`` members the core calls."""
    return {
        "model": _hooks(TAGModelAdapter),
        "policy": _hooks(TAGPolicyAdapter),
        "attention": _hooks(AttentionLayout),
        "model_base": MODEL_BASE_MEMBERS,
        "policy_base": POLICY_BASE_MEMBERS,
    }


def check_model_adapter(model: nn.Module) -> None:
    """A clear error when a built model module lacks what the guided sampler calls."""
    if not isinstance(model, TAGModelAdapter):
        raise TypeError(f"{type(model).__name__} is not a TAG model module (mix in GuidedSamplerMixin).")
    missing = [name for name in MODEL_BASE_MEMBERS if not hasattr(model, name)]
    if missing:
        raise TypeError(
            f"{type(model).__name__} lacks {missing}, which the guided sampler calls on the LeRobot base model "
            "(lerobot_tag.guidance.adapter.MODEL_BASE_MEMBERS)."
        )
