"""The attention layout of tag_smolvla for ``lerobot-tag-attention``.

SmolVLA's expert computes attention in ``SmolVLMWithExpertModel.eager_attention_forward``, which returns
only its output, and every layer calls it through ``get_attention_interface()``. While a chunk is
sampled, that method is shadowed on the instance by a wrapper that calls it unchanged (the chunk is
bit-identical) and, inside a denoising step only (``denoise_step`` is shadowed too, to mark the steps;
the prefix prefill has no action tokens), recomputes the softmax from the same query, key and mask,
checks that it reproduces LeRobot's output, and records it.

The keys: self-attention layers attend over ``[prefix KV cache; suffix]``; cross-attention layers (odd
layers in ``cross_attn`` mode) over the projected prefix only, so their rows carry no weight on the
suffix. The prefix is, per camera in ``prepare_images`` order (present cameras in ``image_features``
order, then the empty ones), two start markers, the connector's tokens and one end marker (markers
only with ``add_image_special_tokens``), then language, the state token and padding.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import torch
from torch import Tensor

from lerobot.policies.common.vla_utils import resize_with_pad

from ...guidance.adapter import AttentionLayout, KeyLayout

START_MARKERS, END_MARKERS = 2, 1  # VLAFlowMatching's global_image_start_token and image_end_token


def attention_probs(attention_mask: Tensor, head_dim: int, query: Tensor, key: Tensor) -> Tensor:
    """The probabilities of ``eager_attention_forward``: (B, heads, queries, keys) from query (B, Lq, H, D),
    key (B, Lk, KV heads, D) (each key head serves H / KV consecutive query heads) and mask (B, Lq, Lk)."""
    groups = query.shape[2] // key.shape[2]
    key = key.repeat_interleave(groups, dim=2)
    scores = torch.matmul(query.float().transpose(1, 2), key.float().permute(0, 2, 3, 1)) * head_dim**-0.5
    scores = torch.where(attention_mask[:, None], scores, torch.finfo(scores.dtype).min)
    return scores.softmax(dim=-1)


class SmolVLAAttentionLayout(AttentionLayout):
    """tag_smolvla: one record per expert call of each denoising step (see the module docstring)."""

    def num_layers(self, policy) -> int:
        vlm = policy.model.vlm_with_expert
        expert_layers = vlm.get_model_layers([vlm.get_vlm_model().text_model, vlm.lm_expert])[1]
        return sum(layer is not None for layer in expert_layers)

    @contextlib.contextmanager
    def recording(self, policy, record: Callable[[int, Tensor], None]) -> Iterator[None]:
        model, vlm = policy.model, policy.model.vlm_with_expert
        attention, denoise = vlm.eager_attention_forward, model.denoise_step
        step = {"inside": False, "calls": 0}  # whether a denoising step runs, and its expert calls so far

        def denoise_step(*args, **kwargs):
            step.update(inside=True, calls=0)
            try:
                return denoise(*args, **kwargs)
            finally:
                step["inside"] = False

        def eager_attention_forward(attention_mask, batch_size, head_dim, query, key, value):
            out = attention(attention_mask, batch_size, head_dim, query, key, value)
            if step["inside"]:
                probs = attention_probs(attention_mask, head_dim, query, key)
                values = value.repeat_interleave(query.shape[2] // value.shape[2], dim=2).transpose(1, 2)
                again = torch.matmul(probs.to(values.dtype), values).transpose(1, 2).reshape(out.shape)
                if not torch.allclose(again, out, atol=1e-4, rtol=1e-3):
                    raise RuntimeError(
                        "the recomputed attention does not reproduce SmolVLMWithExpertModel.eager_attention_forward "
                        "(did LeRobot change it?): lerobot_tag/policies/tag_smolvla/attention.py must follow it."
                    )
                record(step["calls"], probs)
                step["calls"] += 1
            return out

        vlm.eager_attention_forward, model.denoise_step = eager_attention_forward, denoise_step
        try:
            yield
        finally:
            del vlm.eager_attention_forward, model.denoise_step

    def _resolution(self, policy, batch: dict[str, Tensor]) -> tuple[int, int]:
        size = policy.config.resize_imgs_with_padding  # (width, height), or None: the camera's own size
        if size is not None:
            return int(size[1]), int(size[0])
        image = next(batch[k] for k in policy.config.image_features if k in batch)
        return tuple(image.shape[-2:])

    def keys(self, policy, batch: dict[str, Tensor]) -> KeyLayout:
        vlm_config = policy.model.vlm_with_expert.get_vlm_model().config
        resolution = self._resolution(policy, batch)
        cell = vlm_config.vision_config.patch_size * vlm_config.scale_factor  # pixels per connector token
        grid = (resolution[0] // cell, resolution[1] // cell)
        n = grid[0] * grid[1]
        markers = policy.model.add_image_special_tokens
        per_camera = n + (START_MARKERS + END_MARKERS if markers else 0)
        first = START_MARKERS if markers else 0
        present = [k for k in policy.config.image_features if k in batch]
        cameras = {k: slice(i * per_camera + first, i * per_camera + first + n) for i, k in enumerate(present)}
        return KeyLayout(cameras, grid, resolution)

    def to_model_frame(self, policy, masks: Tensor) -> Tensor:
        size = policy.config.resize_imgs_with_padding
        if size is None or tuple(masks.shape[-2:]) == (size[1], size[0]):
            return masks.bool()
        # SmolVLA's own resize-with-pad (left and top), thresholded so that a mask stays a mask.
        resized = resize_with_pad(masks.float()[:, None], int(size[1]), int(size[0]), pad_value=0)
        return resized[:, 0] > 0.5


SMOLVLA_ATTENTION = SmolVLAAttentionLayout()
