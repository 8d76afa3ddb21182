"""Policies provided by lerobot-tag."""
