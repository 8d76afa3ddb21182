"""The attention the action tokens pay to the prefix, read off the model without changing its code.

The layout records the action tokens' attention probabilities of every expert call while one chunk is
sampled (pi0 and pi05: forward hooks on the expert's eager ``GemmaAttention`` modules, which return them;
SmolVLA: a wrapper around its eager attention function), and stops when it is done, so the sampling
itself, and the chunk it returns, are exactly those of a plain call. The mean over heads is kept.

Where a policy's expert computes its attention and how its keys are laid out (which key columns are a
camera's image patches) is the job of its :class:`~lerobot_tag.guidance.adapter.AttentionLayout`, which the
policy's adapter gives (``tag_attention_layout``); this module knows no policy type.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from .. import naming
from ..guidance.adapter import AttentionLayout, KeyLayout, TAGPolicyAdapter


def layout_for(policy) -> AttentionLayout:
    """The policy's attention layout, from its adapter (``tag_attention_layout``)."""
    return policy.tag_attention_layout()


def has_layout(policy_cls: type) -> bool:
    """Whether a TAG policy class provides an attention layout (the adapter hook is overridden)."""
    return getattr(policy_cls, "tag_attention_layout", None) not in (None, TAGPolicyAdapter.tag_attention_layout)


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
    """The layout's recording for the duration of a ``with`` block; ``result(B)`` after it. Every expert call
    inside the block (one per layer and Euler step) is recorded."""

    def __init__(self, policy, batch: dict[str, Tensor]):
        self.policy = policy
        self.layout = layout_for(policy)
        self.keys = self.layout.keys(policy, batch)
        self.num_layers = self.layout.num_layers(policy)
        self._per_layer: list[list[Tensor]] = [[] for _ in range(self.num_layers)]
        self._recording = None

    def _record(self, layer: int, probs: Tensor) -> None:
        self._per_layer[layer].append(probs.detach().float().mean(dim=1))

    def __enter__(self) -> AttentionCapture:
        self._recording = self.layout.recording(self.policy, self._record)
        self._recording.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        recording, self._recording = self._recording, None
        recording.__exit__(*exc)

    def result(self, batch_size: int) -> ActionAttention:
        counts = {len(p) for p in self._per_layer}
        if len(counts) != 1 or not self._per_layer[0]:
            raise RuntimeError(f"uneven or no expert calls per layer: {[len(p) for p in self._per_layer]}")
        # A layer that attends to fewer keys (SmolVLA's cross-attention layers read the prefix only) puts no
        # weight on the rest, the suffix keys that follow the prefix: pad it with zeros to the longest call.
        num_keys = max(p.shape[-1] for layer in self._per_layer for p in layer)
        steps = [
            torch.stack([nn.functional.pad(p[s], (0, num_keys - p[s].shape[-1])) for p in self._per_layer])
            for s in range(counts.pop())
        ]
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
