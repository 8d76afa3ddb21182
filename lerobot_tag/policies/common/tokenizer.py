"""Word-level tokenizers built locally, for the small model sizes and offline full-size runs (no hub access).

The full policies use their base model's tokenizer from the hub (PaliGemma's 257k words, SmolVLM's).
A small model trained from scratch on short manipulation instructions only needs their words;
building the tokenizer in code keeps checkpoints portable (the processor saves the tokenizer's
name, not a path). Each name below is one fixed vocabulary: a checkpoint's embedding table has
exactly its size, so a vocabulary never changes once a checkpoint uses it.

A tokenizer registered with a ``vocab_size`` is padded with unused filler tokens to that size: a
stand-in for a real model's tokenizer of the same table size, for full-size runs with random weights
and no network (timing and memory do not depend on which words the ids stand for, only on the prompt
length, which the processors pad to ``tokenizer_max_length``). ``--policy.tokenizer_name=`` names one
(:data:`OFFLINE_PALIGEMMA_TOKENIZER_NAME` for tag_pi0 and tag_pi05; tag_smolvla's is in
``tag_smolvla/smolvlm_offline.py``). Its ids mean nothing to a pretrained checkpoint.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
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
# name -> the size it is padded to with filler tokens (only the stand-ins of real tokenizers have one).
VOCABULARY_SIZES: dict[str, int] = {}
FILLER_TOKEN = "<unused{}>"


def register_word_tokenizer(
    name: str, words: tuple[str, ...], special_tokens: tuple[str, ...] = (), vocab_size: int | None = None
) -> None:
    """Make ``name`` a built-in word tokenizer (idempotent for the same vocabulary); with ``vocab_size``,
    padded with filler tokens to exactly that many ids (a stand-in of a real tokenizer's table size)."""
    if (
        WORD_TOKENIZERS.get(name, (words, special_tokens)) != (words, special_tokens)
        or VOCABULARY_SIZES.get(name, vocab_size) != vocab_size
    ):
        raise ValueError(f"word tokenizer {name!r} is already registered with another vocabulary")
    if vocab_size is not None and vocab_size < 2 + len(set(words) | set(special_tokens)):
        raise ValueError(f"vocab_size={vocab_size} of {name!r} is smaller than its words and special tokens")
    WORD_TOKENIZERS[name] = (words, special_tokens)
    if vocab_size is not None:
        VOCABULARY_SIZES[name] = vocab_size


# LeRobot's pi0 and pi05 hard-code PaliGemma's vocabulary, 257152 ids (``PaliGemmaWithExpertModel.__init__``,
# ``vlm_config_hf.text_config.vocab_size = 257152``): the stand-in of google/paligemma-3b-pt-224 for offline
# full-size runs has the tiny words, pi05's prompt words and bins, and fillers up to that size.
PALIGEMMA_VOCABULARY_SIZE = 257152
OFFLINE_PALIGEMMA_TOKENIZER_NAME = "lerobot_tag/offline-paligemma-word-tokenizer"
register_word_tokenizer(
    OFFLINE_PALIGEMMA_TOKENIZER_NAME, TINY_VOCABULARY + PI05_PROMPT_VOCABULARY, vocab_size=PALIGEMMA_VOCABULARY_SIZE
)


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
    for i in range(len(vocab), VOCABULARY_SIZES.get(name, 0)):
        vocab[FILLER_TOKEN.format(i)] = i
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


@contextmanager
def standing_in_for(hub_name: str, local_name: str) -> Iterator[None]:
    """While it is open, LeRobot's own ``TokenizerProcessorStep`` built with ``tokenizer_name=hub_name`` (e.g.
    the ``google/paligemma-3b-pt-224`` that ``make_pi0_pre_post_processors`` hard-codes) gets the built-in word
    tokenizer ``local_name`` instead of asking the hub: LeRobot's processors, offline. Any other name still
    goes to transformers' ``AutoTokenizer``. The step saves ``hub_name``, so a pipeline saved in between loads
    from the hub again (or inside this context)."""
    from lerobot.processor import tokenizer_processor

    real = tokenizer_processor.AutoTokenizer

    class StandIn:
        @staticmethod
        def from_pretrained(name, *args, **kwargs):
            if name == hub_name:
                return load_tokenizer(local_name)
            return real.from_pretrained(name, *args, **kwargs)

    tokenizer_processor.AutoTokenizer = StandIn
    try:
        yield
    finally:
        tokenizer_processor.AutoTokenizer = real
