"""Target-Agnostic Guidance, independent of the policy it guides.

- :mod:`.rule`: the guidance rule ``v_u + w (v_c - v_u)`` and the residual norm;
- :mod:`.config`: the TAG config fields and their validation (``TAGConfigMixin``), ``UncondMode``;
- :mod:`.uncond`: the uncond image of a guided camera for each mode;
- :mod:`.sampler`: the guided Euler loop over a model adapter (``GuidedSamplerMixin``);
- :mod:`.policy`: the policy side (``TAGPolicyMixin``): uncond embeddings and their cache, the w == 1
  shortcut, the swap guard in training, strict loading, the model card;
- :mod:`.reference`: the naive two-pass TAG that tests and benchmarks compare against.
"""

from .config import FULL, TAGConfigMixin, UncondMode
from .policy import TAGPolicyMixin
from .rule import residual_norm, tag_velocity
from .sampler import GuidedSamplerMixin

__all__ = [
    "FULL",
    "GuidedSamplerMixin",
    "TAGConfigMixin",
    "TAGPolicyMixin",
    "UncondMode",
    "residual_norm",
    "tag_velocity",
]
