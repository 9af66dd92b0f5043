"""Studio responsiveness in a real browser (Debian's Chromium via Playwright).

Prints (issue 10 goals, the studio with its worker processes as ``tsstudio
serve`` starts it):
* the time from pressing Run to the DA mesh being in the scene for the
  pendulum (goal <= 0.5 s), measured on the server (button callback to mesh
  added) and in the browser (click to the panel showing the solved design);
* Run -> verdict (goal <= 2 s), and beside it the engine alone on the same
  cluster (``synthesize`` and the scene's paths called in this process): their
  ratio is what the studio's path adds;
* the server's CPU load while animating at 30 frames per second.

    python bench/bench_studio.py             (--workers 0: the jobs in threads)
    (screenshots: make screenshot, docs/screenshot.py)
"""

from __future__ import annotations

import argparse
import re
import time

import viser._client_autobuild

GOAL_S = 0.5
"""Run -> DA mesh, s."""
VERDICT_GOAL_S = 2.0
"""Run -> verdict, s."""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--workers", type=int, default=2, help="worker processes (0: threads)"
    )
    ap.add_argument(
        "--nice", type=int, default=None, help="workers' niceness (the studio's)"
    )
    args = ap.parse_args()
    viser._client_autobuild.ensure_client_is_built = lambda: None
    from playwright.sync_api import sync_playwright

    from tests.browser import CHROMIUM_FLAGS, chromium_path
    from tests.e2e.gui import open_tab, wait_ready
    from tsstudio.app import Studio
    from tsstudio.compute import WORKER_NICE

    nice = WORKER_NICE if args.nice is None else args.nice
    st = Studio(host="127.0.0.1", port=0, workers=args.workers, worker_nice=nice)
    print(f"studio with {args.workers} worker processes (nice {nice})")
    st.warmed.wait(300)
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
            verdict_s = time.perf_counter() - pressed[0]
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
            spec = ui.session.spec
            print(
                f"Run -> verdict ({spec.mc_runs} Monte-Carlo runs, {spec.samples} "
                f"V' samples): {verdict_s:.2f} s from the click's arrival "
                f"({total_s:.2f} s from Playwright's click)  ratio to goal "
                f"{verdict_s / VERDICT_GOAL_S:.2f}"
            )
            engine_s = _engine_alone(st, spec)
            print(
                f"engine alone (synthesize + scene paths, same cluster): "
                f"{engine_s:.2f} s; the studio's path adds "
                f"{verdict_s - engine_s:+.2f} s (ratio {verdict_s / engine_s:.2f})"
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


def _engine_alone(st: object, spec: object) -> float:
    """Seconds of ``synthesize`` and the scene's paths in this process, the batch
    work on the studio's cluster (in-process without one)."""
    from tsstudio import cluster
    from tsstudio.compute import scene_paths
    from tsstudio.synthesis.pipeline import synthesize

    with cluster.use(st.cluster):  # type: ignore[attr-defined]
        t0 = time.perf_counter()
        scene_paths(synthesize(spec))  # type: ignore[arg-type]
        return time.perf_counter() - t0


if __name__ == "__main__":
    main()
