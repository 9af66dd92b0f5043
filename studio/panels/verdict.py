"""The verdict's badge and notification colour (architecture.md §6a), shared by
the panels that show a verdict."""

from __future__ import annotations

__all__ = ["BADGE", "COLOR"]

BADGE = {"certified": "🟢", "sample-backed": "🟡", "refuted": "🔴"}
"""The verdict's coloured badge (the word follows it)."""
COLOR = {"certified": "green", "sample-backed": "yellow", "refuted": "red"}
"""The notification colour of a verdict."""
