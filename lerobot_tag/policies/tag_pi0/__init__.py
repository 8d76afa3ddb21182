"""The tag_pi0 policy."""
