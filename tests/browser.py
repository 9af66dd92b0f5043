"""Debian's Chromium as the tests and benchmarks drive it (Playwright, no download)."""

from __future__ import annotations

import shutil

__all__ = ["CHROMIUM_FLAGS", "chromium_path"]

CHROMIUM_FLAGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
)
"""Flags that work on this project's machines (software WebGL, no network)."""


def chromium_path() -> str:
    """The system Chromium (installed by ``make test``)."""
    return shutil.which("chromium") or "/usr/bin/chromium"
