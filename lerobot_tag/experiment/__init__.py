"""The TAG experiment on the built-in tag_clutter env: plan, resumable runner and report."""
