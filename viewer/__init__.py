"""Viewers and exporters: they read episode files, never a live environment."""
