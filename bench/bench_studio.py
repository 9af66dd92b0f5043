"""Studio responsiveness in a real browser (Debian's Chromium via Playwright).

Prints (issue 10 goals, the studio with its worker processes as ``tsstudio
serve`` starts it):
* the time from pressing Run to the DA mesh being in the scene for the
  pendulum (goal <= 0.5 s), measured on the server (button callback to mesh
  added) and in the browser (click to the panel showing the solved design);
* Run -> verdict (goal <= 2 s): the proof's verdict (shown while the sampled
  checks run; they can only contradict it), the final verdict (after the V'
  samples and the Monte-Carlo runs) and the job's end (the scene's paths drawn),
  and beside the job's end the engine alone on the same cluster (``synthesize``
  and the scene's paths called in this process): their ratio is what the
  studio's path adds;
* the server's CPU load while animating at 30 frames per second;
* where the cores went during Run -> verdict: CPU seconds of Chromium (its
  software WebGL renders on the same two cores here), of this process (the
  studio's server and the bench) and of the worker processes.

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

WATCH_JS = """
(patterns) => {
  // the page's own clock: when each text first enters the DOM after the click
  window.__seen = {};
  const tests = patterns.map(([name, re]) => [name, new RegExp(re)]);
  const look = (node) => {
    const walk = document.createTreeWalker(node, NodeFilter.SHOW_TEXT);
    for (let n = node.nodeType === 3 ? node : walk.nextNode(); n; n = walk.nextNode()) {
      for (const [name, re] of tests) {
        if (!(name in window.__seen) && re.test(n.data.trim())) {
          window.__seen[name] = performance.now() - window.__t0;
        }
      }
      if (node.nodeType === 3) break;
    }
  };
  new MutationObserver((records) => {
    for (const r of records) {
      if (r.type === 'characterData') look(r.target);
      else r.addedNodes.forEach(look);
    }
  }).observe(document.body, {childList: true, subtree: true, characterData: true});
  const btn = [...document.querySelectorAll('button')]
    .find(b => b.textContent.trim() === 'Run synthesis');
  window.__t0 = performance.now();
  btn.click();
}
"""
"""Watch for ``patterns`` ((name, regex) pairs, matched on each text node), then
click Run synthesis; ``window.__seen[name]`` is ms from the click."""

SEEN = (
    ("proof", "the sampled checks are running"),
    ("certified", "^certified$"),
    ("final", "^Monte-Carlo: \\d+ of \\d+ runs"),
    ("done", "^done in "),
)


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
    lanes = (
        "no lanes"
        if st.lanes is None
        else f"{len(st.lanes.proof)} proof + {len(st.lanes.checks)} checks workers"
    )
    print(f"studio with {lanes}, nice {nice}")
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

            told: dict[str, float] = {}

            def stamped(name: str, fn: object) -> object:
                def call(*a: object) -> object:
                    told[name] = time.perf_counter() - pressed[0]
                    return fn(*a)  # type: ignore[operator]

                return call

            def timed_start(*args: object, **kw: object) -> object:
                pressed.append(time.perf_counter())
                for name in ("on_proof", "on_verified", "on_done"):
                    kw[name] = stamped(name, kw[name])
                return start(*args, **kw)

            ui.compute.start_synthesis = timed_start  # type: ignore[method-assign]
            t0 = time.perf_counter()
            cpu0 = _cpu_by_group()
            # clicked in the page (as a user's click, without Playwright's
            # actionability waits), each text's arrival timed by the page
            pg.evaluate(WATCH_JS, [list(x) for x in SEEN])
            # the proof follows the solve within milliseconds: either text
            pg.get_by_text(
                re.compile("^verifying…|the sampled checks are running")
            ).first.wait_for()
            browser_s = time.perf_counter() - pressed[0]
            click_s = pressed[0] - t0
            server_s = ui.solved_after
            pg.get_by_text(re.compile("the sampled checks are running")).wait_for()
            pg.get_by_text("certified", exact=True).wait_for()
            proof_s = time.perf_counter() - pressed[0]
            pg.get_by_text(re.compile(r"^Monte-Carlo: \d+ of \d+ runs")).wait_for()
            final_s = time.perf_counter() - pressed[0]
            pg.get_by_text(re.compile(r"^done in ")).wait_for()
            total_s = time.perf_counter() - t0
            verdict_s = time.perf_counter() - pressed[0]
            cpu1 = _cpu_by_group()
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
                "  on the server (the panel's callbacks): proof "
                f"{told['on_proof']:.2f} s, final verdict {told['on_verified']:.2f} s, "
                f"job done {told['on_done']:.2f} s"
            )
            print(
                f"Run -> the proof's verdict (certified, the sampled checks "
                f"running): {proof_s:.2f} s from the click's arrival  ratio to goal "
                f"{proof_s / VERDICT_GOAL_S:.2f}"
            )
            print(
                f"Run -> final verdict ({spec.mc_runs} Monte-Carlo runs, "
                f"{spec.samples} V' samples): {final_s:.2f} s  ratio to goal "
                f"{final_s / VERDICT_GOAL_S:.2f}"
            )
            print(
                f"Run -> job done (the scene's paths drawn): {verdict_s:.2f} s from "
                f"the click's arrival ({total_s:.2f} s from Playwright's click)"
            )
            seen = pg.evaluate("() => window.__seen")
            print(
                "  in the page (its clock, from the click to the text in the DOM): "
                + ", ".join(
                    f"{name} {seen[name] / 1e3:.2f} s"
                    for name, _ in SEEN
                    if name in seen
                )
            )
            if "final" in seen:
                print(
                    f"Run -> final verdict in the page: {seen['final'] / 1e3:.2f} s  "
                    f"ratio to goal {seen['final'] / 1e3 / VERDICT_GOAL_S:.2f}"
                )
            _say_cpu(cpu0, cpu1, total_s)
            cpu0 = _cpu_by_group()
            t0 = time.perf_counter()
            engine_s = _engine_alone(st, spec)
            _say_cpu(cpu0, _cpu_by_group(), time.perf_counter() - t0, "engine alone")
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


def _cpu_by_group() -> dict[int, tuple[str, float]]:
    """Per process: its group and CPU seconds (user + system) so far. Groups:
    "chromium" (this bench's browser), "server" (this process: the studio's
    server and the bench), "workers" (its other descendants: the studio's worker
    processes and Playwright's driver), "other" (the rest of the machine)."""
    import os

    import psutil

    me = psutil.Process(os.getpid())
    kids = {p.pid for p in me.children(recursive=True)}
    out: dict[int, tuple[str, float]] = {}
    for p in psutil.process_iter(["name", "cpu_times"]):
        ct = p.info["cpu_times"]
        if ct is None:
            continue
        name = (p.info["name"] or "").lower()
        if p.pid == me.pid:
            group = "server"
        elif p.pid in kids:
            group = "chromium" if ("chrom" in name or "headless" in name) else "workers"
        else:
            group = "other"
        out[p.pid] = (group, ct.user + ct.system)
    return out


def _cpu_used(
    before: dict[int, tuple[str, float]], after: dict[int, tuple[str, float]]
) -> dict[str, float]:
    """CPU seconds per group between two ``_cpu_by_group`` snapshots (a process
    that ended in between is not counted; one that started counts from 0)."""
    used = {"chromium": 0.0, "server": 0.0, "workers": 0.0, "other": 0.0}
    for pid, (group, cpu) in after.items():
        used[group] += cpu - before.get(pid, (group, 0.0))[1]
    return used


def _say_cpu(
    before: dict[int, tuple[str, float]],
    after: dict[int, tuple[str, float]],
    wall: float,
    label: str = "",
) -> None:
    """Print where the cores went over ``wall`` seconds (``_cpu_used``)."""
    parts = ", ".join(f"{k} {v:.2f}" for k, v in _cpu_used(before, after).items())
    print(
        f"  CPU s over {label + ': ' if label else ''}{wall:.2f} s wall "
        f"({2 * wall:.2f} core-s on 2 cores): {parts}"
    )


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
