"""A word-level tokenizer built locally, for the small model sizes (no hub access).

The full pi0 uses PaliGemma's 257k-word tokenizer from the hub. A small model trained from scratch
on short manipulation instructions only needs their words; building the tokenizer in code keeps
checkpoints portable (the processor saves the name ``TINY_TOKENIZER_NAME``, not a path).
"""

from __future__ import annotations

from functools import lru_cache

PAD, UNK = "[PAD]", "[UNK]"
TINY_TOKENIZER_NAME = "lerobot_tag/tiny-word-tokenizer"

# Words of manipulation instructions: verbs, prepositions, colours, sizes, shapes, places.
TINY_VOCABULARY: tuple[str, ...] = (
    "go", "to", "the", "a", "an", "pick", "up", "and", "place", "put", "it", "in", "into", "on",
    "onto", "at", "of", "move", "push", "grasp", "lift", "reach", "touch", "take", "drop", "near",
    "next", "left", "right", "front", "back", "top", "bottom", "middle", "center", "area", "zone",
    "target", "block", "cube", "box", "ball", "cylinder", "object", "bowl", "plate", "cup", "card",
    "tile", "small", "large", "big", "tiny", "tall", "short", "red", "green", "blue", "yellow",
    "orange", "purple", "pink", "cyan", "magenta", "white", "black", "gray", "grey", "brown", "dark",
    "light", "crimson", "scarlet", "maroon", "navy", "teal", "lime", "olive", "violet", "gold",
)


@lru_cache(maxsize=1)
def build_tiny_tokenizer():
    """A ``PreTrainedTokenizerFast``: lowercase, split on whitespace and punctuation, one id per word."""
    from tokenizers import Tokenizer, models, normalizers, pre_tokenizers
    from transformers import PreTrainedTokenizerFast

    vocab = {PAD: 0, UNK: 1}
    for word in TINY_VOCABULARY:
        vocab.setdefault(word, len(vocab))
    tok = Tokenizer(models.WordLevel(vocab=vocab, unk_token=UNK))
    tok.normalizer = normalizers.Lowercase()
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    return PreTrainedTokenizerFast(tokenizer_object=tok, pad_token=PAD, unk_token=UNK)


def tiny_vocab_size() -> int:
    return len(build_tiny_tokenizer())


def load_tokenizer(name: str):
    """The tokenizer for ``name``: the built-in tiny one, or anything ``AutoTokenizer`` loads."""
    if name == TINY_TOKENIZER_NAME:
        return build_tiny_tokenizer()
    from transformers import AutoTokenizer

    return AutoTokenizer.from_pretrained(name)
