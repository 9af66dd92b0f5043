"""Renew the README's screenshot: the studio after a synthesis and a simulation.

Starts the studio on a free port (read back from the server), opens it in
Debian's headless Chromium at 1280x800, runs the pendulum's synthesis and a
simulation from the DA boundary, pauses the animation and writes the PNG.

    python docs/screenshot.py docs/studio.png      (``make screenshot``)
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import viser._client_autobuild

ROOT = Path(__file__).resolve().parents[1]
VIEWPORT = {"width": 1280, "height": 800}


def main() -> None:
    """Write the screenshot to the path given as the first argument."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="PNG file to write")
    ap.add_argument("--tab", default="Design", help="control tab to show")
    args = ap.parse_args()
    # the bundled client is used as is (its rebuild needs a Node download)
    viser._client_autobuild.ensure_client_is_built = lambda: None
    sys.path.insert(0, str(ROOT))
    from playwright.sync_api import sync_playwright

    from tests.browser import CHROMIUM_FLAGS, chromium_path
    from tsstudio.app import Studio

    st = Studio(host="127.0.0.1", port=0)
    try:
        with sync_playwright() as p:
            br = p.chromium.launch(
                executable_path=chromium_path(), args=list(CHROMIUM_FLAGS)
            )
            pg = br.new_page(viewport=VIEWPORT)
            pg.set_default_timeout(120_000)
            pg.goto(f"http://127.0.0.1:{st.port}/")
            pg.get_by_role("tab", name="Design").click()
            pg.get_by_role("button", name="Run synthesis").click()
            pg.get_by_text("certified", exact=True).wait_for()
            pg.get_by_role("tab", name="Run").click()
            pg.get_by_role("button", name="Simulate", exact=True).click()
            pg.get_by_text(re.compile(r"^frame \d+")).wait_for()
            pg.get_by_text("states", exact=True).wait_for()
            ui = list(st.uis.values())[-1]
            time.sleep(1.0)
            ui.player.playing = False
            ui.player.seek(0.6)
            ui.camera("Both")
            pg.get_by_role("tab", name=args.tab).click()
            close = pg.locator("button.mantine-Notification-closeButton")
            for _ in range(close.count()):
                close.nth(0).click()
            time.sleep(2.0)
            pg.screenshot(path=args.out)
            print(f"wrote {args.out}")
            br.close()
    finally:
        st.stop()


if __name__ == "__main__":
    main()
