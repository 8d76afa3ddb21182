"""``tag_toy``: a fourth TAG type, written for the tests against the adapter interface only.

Its base (:mod:`.toy_flow`) is a small flow-matching policy of its own (patch embeddings, one
self-attention layer over the prefix, a cross-attending action head), not LeRobot's; its TAG adapter
(``configuration_tag_toy``, ``modeling_tag_toy``, ``processor_tag_toy``) implements only
:mod:`lerobot_tag.guidance.adapter`. Its size in lines is the cost of a new TAG type.
"""

from .configuration_tag_toy import TAGToyConfig
from .processor_tag_toy import make_tag_toy_pre_post_processors

__all__ = ["TAGToyConfig", "make_tag_toy_pre_post_processors"]
