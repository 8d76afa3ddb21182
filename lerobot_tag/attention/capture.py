"""The attention the action tokens pay to the prefix, read off the model without changing its code.

LeRobot's pi0 and pi05 run the action expert with eager attention at inference, and each of the
expert's ``GemmaAttention`` modules returns its attention probabilities next to its output. Forward
hooks on those modules copy the probabilities (mean over heads, action-token rows only) while one
chunk is sampled and are removed when it is done, so the sampling itself, and the chunk it returns,
are exactly those of a plain call. Nothing of LeRobot's model code is copied or patched.

Where a policy keeps its attention modules and how its keys are laid out (which key columns are a
camera's image patches) is the job of an :class:`AttentionLayout`, one per policy family.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from lerobot.policies.common.vla_utils import resize_with_pad_torch

from .. import naming


@dataclass(frozen=True)
class KeyLayout:
    """Which attention keys are a camera's image patches, and the patch grid they come from."""

    cameras: dict[str, slice]  # full camera key -> its patch tokens among the keys
    grid: tuple[int, int]  # patch rows, patch columns (row-major token order)
    resolution: tuple[int, int]  # the model's image size (H, W), after its resize-with-pad

    @property
    def num_patches(self) -> int:
        return self.grid[0] * self.grid[1]


class AttentionLayout:
    """What a policy family tells the capture: its expert's attention modules and its key layout."""

    def modules(self, policy) -> list[nn.Module]:
        """One attention module per expert layer whose forward returns ``(output, probs (B, H, Q, K))``."""
        raise NotImplementedError

    def num_action_queries(self, policy) -> int:
        """The action tokens are the last this many query rows of each expert call."""
        raise NotImplementedError

    def keys(self, policy, batch: dict[str, Tensor]) -> KeyLayout:
        raise NotImplementedError

    def to_model_frame(self, policy, masks: Tensor) -> Tensor:
        """Camera-sized masks (N, H, W) as the model sees the image: (N, *resolution), bool."""
        raise NotImplementedError


class PaliGemmaAttentionLayout(AttentionLayout):
    """tag_pi0 and tag_pi05: the Gemma expert attends over ``[prefix KV cache; suffix]``.

    The prefix is each camera's SigLIP patch tokens, cameras in ``image_features`` order with the
    ones present in the batch first (as the base policy's ``_preprocess_images`` orders them), then
    the language tokens. The suffix ends with the chunk's action tokens (pi0 puts a state token
    before them, pi05 has none), so the action rows are the last ``chunk_size`` queries for both.
    """

    def modules(self, policy) -> list[nn.Module]:
        return [layer.self_attn for layer in policy.model.paligemma_with_expert.gemma_expert.model.layers]

    def num_action_queries(self, policy) -> int:
        return policy.config.chunk_size

    def keys(self, policy, batch: dict[str, Tensor]) -> KeyLayout:
        vision = policy.model.paligemma_with_expert.paligemma.config.vision_config
        resolution = tuple(policy.config.image_resolution)
        grid = (resolution[0] // vision.patch_size, resolution[1] // vision.patch_size)
        n = grid[0] * grid[1]
        present = [k for k in policy.config.image_features if k in batch]
        return KeyLayout({k: slice(i * n, (i + 1) * n) for i, k in enumerate(present)}, grid, resolution)

    def to_model_frame(self, policy, masks: Tensor) -> Tensor:
        resolution = tuple(policy.config.image_resolution)
        if tuple(masks.shape[-2:]) == resolution:
            return masks.bool()
        # The base policy's own resize-with-pad (channels last), nearest so that a mask stays a mask.
        resized = resize_with_pad_torch(masks.float()[..., None], *resolution, mode="nearest")
        return resized[..., 0] > 0.5


LAYOUTS: dict[str, AttentionLayout] = {"tag_pi0": PaliGemmaAttentionLayout(), "tag_pi05": PaliGemmaAttentionLayout()}


def layout_for(policy) -> AttentionLayout:
    try:
        return LAYOUTS[policy.name]
    except KeyError:
        raise NotImplementedError(
            f"no attention layout for {policy.name!r} (known: {sorted(LAYOUTS)}). tag_smolvla needs one of its "
            "own: its expert computes attention in SmolVLMWithExpertModel.eager_attention_forward, which returns "
            "no probabilities, and half its layers cross-attend to projected VLM states; see docs/attention.md."
        ) from None


@dataclass
class ActionAttention:
    """The action tokens' attention of one sampled chunk, mean over heads.

    ``steps[s]`` is Euler step ``s``: (layers, rows, action tokens, keys), each row a distribution
    over all keys (prefix and suffix). A guided step has 2B rows, cond first, then uncond (the
    sampler's 2B batch); a step outside the guidance interval, or a w = 1 chunk, has B rows, cond only.
    """

    steps: list[Tensor]
    batch_size: int
    layout: KeyLayout

    def cond(self) -> Tensor:
        """(steps, layers, B, action tokens, keys): the branch that sees the real images."""
        return torch.stack([s[:, : self.batch_size] for s in self.steps])

    @property
    def uncond_steps(self) -> list[int]:
        return [i for i, s in enumerate(self.steps) if s.shape[1] == 2 * self.batch_size]

    def uncond(self) -> Tensor | None:
        """(guided steps, layers, B, action tokens, keys), or None when no step was guided."""
        guided = [self.steps[i][:, self.batch_size :] for i in self.uncond_steps]
        return torch.stack(guided) if guided else None

    def patches(self, weights: Tensor, camera: str) -> Tensor:
        """The columns of ``weights`` (..., keys) that are ``camera``'s patches: (..., patches)."""
        return weights[..., self.layout.cameras[naming.camera_key(camera)]]


class AttentionCapture:
    """Hooks on the expert's attention modules for the duration of a ``with`` block; ``result(B)``
    after it. Every expert call inside the block (one per Euler step) is recorded."""

    def __init__(self, policy, batch: dict[str, Tensor]):
        self.policy = policy
        self.layout = layout_for(policy)
        self.keys = self.layout.keys(policy, batch)
        self.modules = self.layout.modules(policy)
        self.num_actions = self.layout.num_action_queries(policy)
        self._per_layer: list[list[Tensor]] = [[] for _ in self.modules]
        self._handles: list = []

    def _hook(self, layer: int):
        def hook(module, args, output):
            probs = output[1] if isinstance(output, tuple) and len(output) > 1 else None
            if probs is None:
                raise RuntimeError(
                    f"{type(module).__name__} returned no attention probabilities: the expert is not running eager "
                    "attention (LeRobot's pi0/pi05 denoise step sets it; a compiled or sdpa model returns none)."
                )
            self._per_layer[layer].append(probs[:, :, -self.num_actions :].detach().float().mean(dim=1))

        return hook

    def __enter__(self) -> AttentionCapture:
        self._handles = [m.register_forward_hook(self._hook(i)) for i, m in enumerate(self.modules)]
        return self

    def __exit__(self, *exc) -> None:
        for h in self._handles:
            h.remove()
        self._handles = []

    def result(self, batch_size: int) -> ActionAttention:
        counts = {len(p) for p in self._per_layer}
        if len(counts) != 1 or not self._per_layer[0]:
            raise RuntimeError(f"uneven or no expert calls per layer: {[len(p) for p in self._per_layer]}")
        steps = [torch.stack([p[s] for p in self._per_layer]) for s in range(counts.pop())]
        num_keys = steps[0].shape[-1]
        end = max(s.stop for s in self.keys.cameras.values())
        if end > num_keys:
            raise RuntimeError(f"the key layout needs {end} keys, the expert attended over {num_keys}")
        return ActionAttention(steps, batch_size, self.keys)


@torch.no_grad()
def capture_chunk(policy, batch: dict[str, Tensor], noise: Tensor | None = None) -> tuple[Tensor, ActionAttention]:
    """``policy.predict_action_chunk(batch, noise=noise)`` and the attention its action tokens paid.

    The policy's own settings decide the path: ``guidance_scale == 1`` is the plain policy (cond rows
    only), otherwise the guided sampler (cond and uncond rows).
    """
    batch_size = next(batch[k] for k in policy.config.image_features if k in batch).shape[0]
    policy.reset()
    with AttentionCapture(policy, batch) as cap:
        chunk = policy.predict_action_chunk(batch, noise=noise)
    return chunk, cap.result(batch_size)
