"""Moved to :mod:`lerobot_tag.cli_help`, which every CLI of the package shares; re-exported here for the
callers that still import it from this module."""

from ..cli_help import default_text, format_help, selected_choice

__all__ = ["default_text", "format_help", "selected_choice"]
