"""Parts the TAG policy types share that are not guidance: word tokenizers, PaliGemma sizes, convert."""
