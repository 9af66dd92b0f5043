"""Studio responsiveness in a real browser (Debian's Chromium via Playwright).

Prints (issue 3 goals):
* the time from pressing Run to the DA mesh being in the scene for the
  pendulum (goal <= 1 s), measured on the server (button callback to mesh
  added) and in the browser (click to the panel showing the solved design);
* the server's CPU load while animating at 30 frames per second.

    python bench/bench_studio.py   (screenshots: make screenshot, docs/screenshot.py)
"""

from __future__ import annotations

import argparse
import re
import time

import viser._client_autobuild

GOAL_S = 1.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.parse_args()  # --help only
    viser._client_autobuild.ensure_client_is_built = lambda: None
    from playwright.sync_api import sync_playwright

    from tests.browser import CHROMIUM_FLAGS, chromium_path
    from tests.e2e.gui import open_tab, wait_ready
    from tsstudio.app import Studio

    st = Studio(host="127.0.0.1", port=0)
    try:
        with sync_playwright() as p:
            br = p.chromium.launch(
                executable_path=chromium_path(), args=list(CHROMIUM_FLAGS)
            )
            pg = br.new_page(viewport={"width": 1440, "height": 900})
            pg.set_default_timeout(120_000)
            pg.goto(f"http://127.0.0.1:{st.port}/")
            wait_ready(pg)
            open_tab(pg, "Design")
            ui = list(st.uis.values())[-1]
            pressed: list[float] = []
            start = ui.compute.start_synthesis

            def timed_start(*args: object, **kw: object) -> object:
                pressed.append(time.perf_counter())
                return start(*args, **kw)

            ui.compute.start_synthesis = timed_start  # type: ignore[method-assign]
            t0 = time.perf_counter()
            pg.get_by_role("button", name="Run synthesis").click()
            pg.get_by_text("verifying…").wait_for()
            browser_s = time.perf_counter() - pressed[0]
            click_s = pressed[0] - t0
            server_s = ui.solved_after
            pg.get_by_text("certified", exact=True).wait_for()
            total_s = time.perf_counter() - t0
            print(
                f"Run -> DA mesh in the scene (server):  {server_s:.3f} s  "
                f"ratio to goal {server_s / GOAL_S:.2f}"
            )
            print(
                f"Run -> solved design shown (browser): {browser_s:.3f} s  "
                f"ratio to goal {browser_s / GOAL_S:.2f}"
            )
            print(
                f"(Playwright's click took {click_s:.2f} s to reach the server: "
                "its actionability checks wait on frames, slow in software WebGL)"
            )
            print(
                "Run -> verdict (1000 Monte-Carlo runs, 2e5 V' samples): "
                f"{total_s:.2f} s"
            )
            open_tab(pg, "Run")
            pg.get_by_role("button", name="Simulate", exact=True).click()
            pg.get_by_text(re.compile(r"^frame \d+")).wait_for()
            time.sleep(1.0)
            c0, w0, f0 = time.process_time(), time.perf_counter(), ui.player.frame
            time.sleep(5.0)
            c1, w1, f1 = time.process_time(), time.perf_counter(), ui.player.frame
            frames = (f1 - f0) % len(ui.player.trace.t)
            print(
                f"animating: {frames / (w1 - w0):.1f} frames/s shown, server CPU "
                f"{100 * (c1 - c0) / (w1 - w0):.1f} % of one core"
            )
            br.close()
    finally:
        st.stop()


if __name__ == "__main__":
    main()
