"""Where a TAG policy's action tokens look: attention capture, the target attention share, figures.

- :mod:`.capture`: the action tokens' attention over the prefix for one call (``capture_chunk``), through
  the :class:`~lerobot_tag.guidance.adapter.AttentionLayout` each TAG type's adapter gives;
- :mod:`.share`: patch coverage of an object mask and the attention share on it;
- :mod:`.scene`: a tag_clutter scene of an experiment setting with exact target and distractor masks;
- :mod:`.analysis`: one scene's plain and guided chunk and their shares;
- :mod:`.figure`: heatmaps over the camera and uncond images, the demo's figure;
- :mod:`.cli`: ``lerobot-tag-attention``, resumable over scenes; :mod:`.report`: ``docs/attention.md``.

It is a diagnostic beside the policy, not part of inference: nothing under :mod:`lerobot_tag.guidance`
or the policies imports it (the layouts live with the adapters, on the interface of ``guidance.adapter``).
"""

from .capture import ActionAttention, AttentionCapture, AttentionLayout, KeyLayout, capture_chunk, layout_for
from .share import attention_share, chance, covered_patches, object_shares, patch_fractions

__all__ = [
    "ActionAttention",
    "AttentionCapture",
    "AttentionLayout",
    "KeyLayout",
    "attention_share",
    "capture_chunk",
    "chance",
    "covered_patches",
    "layout_for",
    "object_shares",
    "patch_fractions",
]
