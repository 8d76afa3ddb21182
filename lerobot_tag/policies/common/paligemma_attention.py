"""The attention layout of tag_pi0 and tag_pi05 for ``lerobot-tag-attention``.

LeRobot's pi0 and pi05 run the action expert with eager attention at inference, and each of the
expert's ``GemmaAttention`` modules returns its attention probabilities next to its output. Forward
hooks on those modules copy them while a chunk is sampled; nothing of LeRobot's model code is
copied or patched.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

from torch import Tensor, nn

from lerobot.policies.common.vla_utils import resize_with_pad_torch

from ...guidance.adapter import AttentionLayout, KeyLayout


class PaliGemmaAttentionLayout(AttentionLayout):
    """tag_pi0 and tag_pi05: the Gemma expert attends over ``[prefix KV cache; suffix]``.

    The prefix is each camera's SigLIP patch tokens, cameras in ``image_features`` order with the
    ones present in the batch first (as the base policy's ``_preprocess_images`` orders them), then
    the language tokens. The suffix ends with the chunk's action tokens (pi0 puts a state token
    before them, pi05 has none), so the action rows are the last ``chunk_size`` queries for both.
    """

    def _modules(self, policy) -> list[nn.Module]:
        return [layer.self_attn for layer in policy.model.paligemma_with_expert.gemma_expert.model.layers]

    def num_layers(self, policy) -> int:
        return len(self._modules(policy))

    @contextlib.contextmanager
    def recording(self, policy, record: Callable[[int, Tensor], None]) -> Iterator[None]:
        actions = policy.config.chunk_size

        def hook_for(layer: int):
            def hook(module, args, output):
                probs = output[1] if isinstance(output, tuple) and len(output) > 1 else None
                if probs is None:
                    raise RuntimeError(
                        f"{type(module).__name__} returned no attention probabilities: the expert is not running "
                        "eager attention (LeRobot's pi0/pi05 denoise step sets it; a compiled or sdpa model "
                        "returns none)."
                    )
                record(layer, probs[:, :, -actions:])

            return hook

        handles = [m.register_forward_hook(hook_for(i)) for i, m in enumerate(self._modules(policy))]
        try:
            yield
        finally:
            for h in handles:
                h.remove()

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


PALIGEMMA_ATTENTION = PaliGemmaAttentionLayout()
