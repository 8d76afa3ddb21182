"""Word-level tokenizers built locally, for the small model sizes (no hub access).

The full policies use their base model's tokenizer from the hub (PaliGemma's 257k words, SmolVLM's).
A small model trained from scratch on short manipulation instructions only needs their words;
building the tokenizer in code keeps checkpoints portable (the processor saves the tokenizer's
name, not a path). Each name below is one fixed vocabulary: a checkpoint's embedding table has
exactly its size, so a vocabulary never changes once a checkpoint uses it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from lerobot.processor import ProcessorStepRegistry, TokenizerProcessorStep

PAD, UNK = "[PAD]", "[UNK]"

# Words of manipulation instructions: verbs, prepositions, colours, sizes, shapes, places.
TINY_VOCABULARY: tuple[str, ...] = (
    "go",
    "to",
    "the",
    "a",
    "an",
    "pick",
    "up",
    "and",
    "place",
    "put",
    "it",
    "in",
    "into",
    "on",
    "onto",
    "at",
    "of",
    "move",
    "push",
    "grasp",
    "lift",
    "reach",
    "touch",
    "take",
    "drop",
    "near",
    "next",
    "left",
    "right",
    "front",
    "back",
    "top",
    "bottom",
    "middle",
    "center",
    "area",
    "zone",
    "target",
    "block",
    "cube",
    "box",
    "ball",
    "cylinder",
    "object",
    "bowl",
    "plate",
    "cup",
    "card",
    "tile",
    "small",
    "large",
    "big",
    "tiny",
    "tall",
    "short",
    "red",
    "green",
    "blue",
    "yellow",
    "orange",
    "purple",
    "pink",
    "cyan",
    "magenta",
    "white",
    "black",
    "gray",
    "grey",
    "brown",
    "dark",
    "light",
    "crimson",
    "scarlet",
    "maroon",
    "navy",
    "teal",
    "lime",
    "olive",
    "violet",
    "gold",
)
# pi05 writes the state into the prompt: "Task: <text>, State: <bin> <bin> ...;\nAction: ", bins 0-255.
PI05_PROMPT_VOCABULARY: tuple[str, ...] = ("task", "state", "action", ":", ",", ";", *map(str, range(256)))

TINY_TOKENIZER_NAME = "lerobot_tag/tiny-word-tokenizer"
TINY_PI05_TOKENIZER_NAME = "lerobot_tag/tiny-word-tokenizer-pi05"

# name -> (words, extra special tokens). Other policies add theirs with ``register_word_tokenizer``.
WORD_TOKENIZERS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    TINY_TOKENIZER_NAME: (TINY_VOCABULARY, ()),
    TINY_PI05_TOKENIZER_NAME: (TINY_VOCABULARY + PI05_PROMPT_VOCABULARY, ()),
}


def register_word_tokenizer(name: str, words: tuple[str, ...], special_tokens: tuple[str, ...] = ()) -> None:
    """Make ``name`` a built-in word tokenizer (idempotent for the same vocabulary)."""
    if WORD_TOKENIZERS.get(name, (words, special_tokens)) != (words, special_tokens):
        raise ValueError(f"word tokenizer {name!r} is already registered with another vocabulary")
    WORD_TOKENIZERS[name] = (words, special_tokens)


@cache
def build_word_tokenizer(name: str):
    """A ``PreTrainedTokenizerFast``: lowercase, split on whitespace and punctuation, one id per word;
    special tokens (e.g. SmolVLM's image markers) get ids after the words and are never split."""
    from tokenizers import Tokenizer, models, normalizers, pre_tokenizers
    from transformers import PreTrainedTokenizerFast

    words, special = WORD_TOKENIZERS[name]
    vocab = {PAD: 0, UNK: 1}
    for word in (*words, *special):
        vocab.setdefault(word, len(vocab))
    tok = Tokenizer(models.WordLevel(vocab=vocab, unk_token=UNK))
    tok.normalizer = normalizers.Lowercase()
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    extra = {"extra_special_tokens": list(special)} if special else {}
    return PreTrainedTokenizerFast(tokenizer_object=tok, pad_token=PAD, unk_token=UNK, **extra)


def load_tokenizer(name: str):
    """The tokenizer for ``name``: a built-in word tokenizer, or anything ``AutoTokenizer`` loads."""
    if name in WORD_TOKENIZERS:
        return build_word_tokenizer(name)
    from transformers import AutoTokenizer

    return AutoTokenizer.from_pretrained(name)


@ProcessorStepRegistry.register(name="tag_tokenizer_processor")
@dataclass
class TAGTokenizerProcessorStep(TokenizerProcessorStep):
    """LeRobot's tokenizer step that also knows the package's built-in word tokenizers by name."""

    def __post_init__(self):
        if self.tokenizer is None and self.tokenizer_name in WORD_TOKENIZERS:
            self.input_tokenizer = load_tokenizer(self.tokenizer_name)
            return
        super().__post_init__()


@ProcessorStepRegistry.register(name="tag_pi0_tokenizer_processor")
@dataclass
class LegacyTAGPI0TokenizerProcessorStep(TAGTokenizerProcessorStep):
    """The same step under the name tag_pi0 checkpoints saved before the shared core (kept loadable)."""
