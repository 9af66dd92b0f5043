"""Several browser clients on one studio (a class), in Debian's Chromium.

One studio server with its worker processes (a dask LocalCluster, as
``tsstudio serve`` starts it); N clients press Run synthesis at once while one
more, idle client does cheap round trips (a bad u_max, Apply limits, its
message). Prints (issue 10 goals: each verdict <= 2x the single-client time,
the idle round trip p95 < 300 ms):

* the single-client Run -> verdict time (server: the click's arrival to the
  verdict's delivery; browser: Playwright's click to the verdict shown);
* each concurrent client's Run -> verdict time and its ratio to the single time,
  and whether each client's det Q equals the single-client value, twice: all
  on the same design (a class on one preset: the studio computes a design in
  flight once, ``jobs.Shared``), then each on its own design (the preset with
  its own Monte-Carlo seed: the same work, nothing shared);
* the idle client's round trip alone and while the others synthesise
  (p50 / p95 / max), timed inside the page (click to the message in the DOM);
* with ``--repeat K`` (default 3): the single-client time is the median of K
  runs, each scenario runs K times, and a summary gives each repeat's worst
  ratios and the idle round trips pooled over the repeats (a scenario's few
  seconds hold only 5-22 trips, so one repeat's p95 is about its maximum).

    python bench/bench_load.py              (N = 4)
    python bench/bench_load.py --eight      (N = 4, then N = 8)
    python bench/bench_load.py --clients 2 --mc-runs 300 --workers 2

The clients' pages are left until this bench's Chromium is idle (< 0.2
cores over a second) before anything is timed: freshly opened pages keep
software WebGL busy for tens of seconds, the harness's start, not the studio's
serving; the wait is printed.

With W worker processes the jobs run W at a time, first come first served; a
job that finds idle workers spreads its verification's batches over them.
"""

from __future__ import annotations

import argparse
import faulthandler
import signal
import statistics
import time

import viser._client_autobuild

VERDICT_GOAL = 2.0
"""Each concurrent verdict within this many single-client times."""
ROUND_TRIP_GOAL_S = 0.3
"""Idle client's round-trip p95 goal, s."""

ROUND_TRIP_JS = """
async (needle) => {
  const btn = [...document.querySelectorAll('button')]
    .find(b => b.textContent.trim() === 'Apply limits');
  const t0 = performance.now();
  const seen = () => document.body.textContent.includes(needle);
  const done = new Promise(resolve => {
    const obs = new MutationObserver(() => {
      if (seen()) { obs.disconnect(); resolve(performance.now() - t0); }
    });
    obs.observe(document.body, {childList: true, subtree: true, characterData: true});
  });
  btn.click();
  return await done;
}
"""
"""Click Apply limits and return the ms until ``needle`` is in the page."""

ENABLED_JS = """
(label) => [...document.querySelectorAll('button')]
  .some(b => b.textContent.trim() === label && !b.disabled)
"""

CLICK_AT_JS = """
([label, at]) => { setTimeout(() => [...document.querySelectorAll('button')]
  .find(b => b.textContent.trim() === label).click(), Math.max(0, at - Date.now())); }
"""
"""Click at the epoch time ``at`` (ms; every page shares the system clock), not
now: every page is told first, then they all click at that moment, rather than
one Playwright round trip after another; busy pages still fire late, so each
scenario prints how far apart the clicks reached the server."""

CLICK_LEAD_S = 0.5
"""How far ahead the clicks are scheduled (more than the evaluates take)."""


class Timed:
    """Wraps a client's ``start_synthesis``: the press, the proof's verdict, the
    final verdict and the job's end (the scene's paths), on the server."""

    def __init__(self, ui: object) -> None:
        self.ui = ui
        self.pressed: float | None = None
        self.done: float | None = None
        self.stages: dict[str, float] = {}
        self.det_q: float | None = None
        self.verdict = ""
        start = ui.compute.start_synthesis  # type: ignore[attr-defined]

        def stamped(name: str, fn: object) -> object:
            def call(*a: object) -> object:
                self.stages[name] = time.perf_counter()
                return None if fn is None else fn(*a)  # type: ignore[operator]

            return call

        def timed(*args: object, on_done: object = None, **kw: object) -> object:
            self.pressed, self.done = time.perf_counter(), None
            self.stages = {}
            for name in ("on_proof", "on_verified"):
                kw[name] = stamped(name, kw.get(name))

            def finished(design: object) -> None:
                self.done = time.perf_counter()
                self.det_q = design.det_Q  # type: ignore[attr-defined]
                ver = design.verification  # type: ignore[attr-defined]
                self.verdict = ver.verdict if ver is not None else "none"
                if on_done is not None:
                    on_done(design)  # type: ignore[operator]

            return start(*args, on_done=finished, **kw)

        ui.compute.start_synthesis = timed  # type: ignore[attr-defined]

    @property
    def seconds(self) -> float:
        assert self.pressed is not None and self.done is not None
        return self.done - self.pressed

    def stage(self, name: str) -> float:
        """Seconds from the press to ``on_proof`` / ``on_verified``."""
        assert self.pressed is not None
        return self.stages[name] - self.pressed


def _open(browser: object, studio: object, tab: str) -> tuple[object, Timed]:
    from tests.e2e.gui import open_tab, wait_ready

    before = set(studio.uis)  # type: ignore[attr-defined]
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})  # type: ignore[attr-defined]
    pg = ctx.new_page()
    pg.set_default_timeout(600_000)
    pg.goto(f"http://127.0.0.1:{studio.port}/")  # type: ignore[attr-defined]
    wait_ready(pg)
    while not set(studio.uis) - before:  # type: ignore[attr-defined]
        time.sleep(0.02)
    (cid,) = set(studio.uis) - before  # type: ignore[attr-defined]
    open_tab(pg, tab)
    return pg, Timed(studio.uis[cid])  # type: ignore[attr-defined]


def _round_trip(pg: object, ui: object, k: int) -> float:
    """One idle round trip (s): a bad u_max typed (untimed), Apply, the message."""
    from tests.e2e.gui import set_number

    bad = -3 - (k % 2)  # alternate, so each message is new
    set_number(pg, "u_max [V]", str(bad))
    box = next(iter(ui.limits.inputs.values())).u_max  # type: ignore[attr-defined]
    while box.value != bad:  # the typed value reached the server
        time.sleep(0.005)
    ms = pg.evaluate(ROUND_TRIP_JS, f"u_max[0] = {bad} V: must be")  # type: ignore[attr-defined]
    return ms / 1e3


def _say(*args: object) -> None:
    print(*args, flush=True)


def _quantiles(xs: list[float]) -> str:
    if not xs:
        return "no samples"
    q = sorted(xs)
    p95 = q[min(len(q) - 1, int(round(0.95 * (len(q) - 1))))]
    return (
        f"p50 {1e3 * statistics.median(q):.0f} ms, p95 {1e3 * p95:.0f} ms, "
        f"max {1e3 * q[-1]:.0f} ms ({len(q)} round trips)"
    )


SETTLED_CORES = 0.2
"""The browsers count as settled below this many cores of CPU over a second."""


def _settle(timeout: float = 120.0) -> tuple[float, float]:
    """Wait until this bench's Chromium is idle: (seconds waited, its cores in
    the last second). Freshly opened pages keep software WebGL busy for tens of
    seconds (4 pages: 1.6-1.8 cores 8-14 s after opening, 0.1 core after 40 s),
    which is the harness's start, not the studio's serving."""
    from bench.bench_studio import _cpu_by_group, _cpu_used

    t0 = time.perf_counter()
    while True:
        a = _cpu_by_group()
        time.sleep(1.0)
        cores = _cpu_used(a, _cpu_by_group())["chromium"]
        if cores < SETTLED_CORES or time.perf_counter() - t0 > timeout:
            return time.perf_counter() - t0, cores


def _wait(timed: list[Timed], timeout: float = 1800.0) -> None:
    end = time.monotonic() + timeout
    while any(t.done is None for t in timed):
        if time.monotonic() > end:
            raise TimeoutError("the syntheses did not finish")
        time.sleep(0.02)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--clients", type=int, default=4, help="N synthesising clients")
    ap.add_argument("--eight", action="store_true", help="then N = 8 as well")
    ap.add_argument("--workers", type=int, default=2, help="worker processes")
    ap.add_argument(
        "--no-lanes",
        action="store_true",
        help="one task per job through the gate (no proof lane)",
    )
    ap.add_argument(
        "--mc-runs", type=int, default=None, help="Monte-Carlo runs (preset's)"
    )
    ap.add_argument(
        "--same-only",
        action="store_true",
        help="only the clients on the same design (not also each on its own)",
    )
    ap.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="single-client runs (their median is the baseline) and repeats of "
        "each scenario (default 3)",
    )
    ap.add_argument(
        "--nice",
        type=int,
        default=None,
        help="niceness of the worker processes (default the studio's)",
    )
    args = ap.parse_args()
    faulthandler.register(signal.SIGUSR1)  # kill -USR1 <pid>: where it waits
    viser._client_autobuild.ensure_client_is_built = lambda: None
    from playwright.sync_api import sync_playwright

    from bench.bench_studio import _cpu_by_group, _say_cpu
    from tests.browser import CHROMIUM_FLAGS, chromium_path
    from tsstudio.app import Studio
    from tsstudio.presets import get_preset

    spec = get_preset("pendulum/exp-1").spec
    if args.mc_runs is not None:
        spec = spec.replace(mc_runs=args.mc_runs)
    t0 = time.perf_counter()
    from tsstudio.compute import WORKER_NICE

    nice = WORKER_NICE if args.nice is None else args.nice
    st = Studio(
        host="127.0.0.1",
        port=0,
        spec=spec,
        workers=args.workers,
        worker_nice=nice,
        lanes=not args.no_lanes,
    )
    lanes = (
        "no lanes"
        if st.lanes is None
        else f"{len(st.lanes.proof)} proof + {len(st.lanes.checks)} checks workers"
    )
    _say(
        f"studio with {args.workers} worker processes ({lanes}) (nice {nice}): "
        "started in "
        f"{time.perf_counter() - t0:.1f} s; pendulum/exp-1, "
        f"{spec.mc_runs} Monte-Carlo runs, {spec.samples} V' samples"
    )
    st.warmed.wait(300)
    sizes = [args.clients] + ([8] if args.eight and args.clients != 8 else [])
    try:
        with sync_playwright() as p:
            br = p.chromium.launch(
                executable_path=chromium_path(), args=list(CHROMIUM_FLAGS)
            )
            idle_pg, idle = _open(br, st, "Model")
            alone = [_round_trip(idle_pg, idle.ui, k) for k in range(20)]
            _say(f"idle round trip, nothing running: {_quantiles(alone)}")

            pages = [_open(br, st, "Design") for _ in range(max(sizes))]
            waited, cores = _settle()
            _say(
                f"browsers settled after {waited:.1f} s (Chromium {cores:.2f} cores "
                f"over the last second; goal < {SETTLED_CORES:g})"
            )
            pg0, t_single = pages[0]
            base: dict[str, list[float]] = {
                "on_proof": [],
                "on_verified": [],
                "done": [],
            }
            attempts = ["first (cold worker)"] + [
                f"single client {k + 1}" for k in range(max(1, args.repeat))
            ]
            for attempt in attempts:
                while t_single.ui.compute.jobs.busy():
                    time.sleep(0.01)
                t_single.pressed = t_single.done = None
                w0 = time.perf_counter()
                pg0.get_by_role("button", name="Run synthesis").click()  # type: ignore[attr-defined]
                while t_single.pressed is None:
                    time.sleep(0.005)
                _wait([t_single])
                while t_single.ui.compute.jobs.busy():  # the GUI got the verdict
                    time.sleep(0.01)
                browser_s = time.perf_counter() - w0
                _say(
                    f"{attempt}: Run -> the proof's verdict "
                    f"{t_single.stage('on_proof'):.2f} s, final verdict "
                    f"{t_single.stage('on_verified'):.2f} s, job done "
                    f"{t_single.seconds:.2f} s on the server, "
                    f"{browser_s:.2f} s from Playwright's click "
                    f"({t_single.verdict}, det Q = {t_single.det_q:.6g})"
                )
                if attempt != attempts[0]:
                    for key in ("on_proof", "on_verified"):
                        base[key].append(t_single.stage(key))
                    base["done"].append(t_single.seconds)
            ref_q = t_single.det_q
            single = statistics.median(base["done"])
            single_of = {
                k: statistics.median(base[k]) for k in ("on_proof", "on_verified")
            }
            _say(
                f"single-client baseline (median of {len(base['done'])}): the proof's "
                f"verdict {single_of['on_proof']:.2f} s, final verdict "
                f"{single_of['on_verified']:.2f} s, job done {single:.2f} s"
            )

            summary: dict[tuple[int, str], dict[str, list]] = {}
            scenarios = [("the same design (a class on one preset)", False)]
            if not args.same_only:
                scenarios.append(("each its own design (its own seed)", True))
            for n, (what_run, distinct), r in (
                (n, sc, r)
                for n in sizes
                for sc in scenarios
                for r in range(max(1, args.repeat))
            ):
                key_run = (n, what_run)
                group = pages[:n]
                for i, (_, t) in enumerate(group):
                    with t.ui.session.lock:  # type: ignore[attr-defined]
                        t.ui.session.spec = (  # type: ignore[attr-defined]
                            spec.replace(seed=spec.seed + 1 + i) if distinct else spec
                        )
                for _, t in group:
                    t.pressed = t.done = None
                # the last run's end reached every browser; poll on timers: a
                # background page gets no animation frames (rAF polling hung)
                for pg, _ in group:
                    pg.wait_for_function(  # type: ignore[attr-defined]
                        ENABLED_JS, arg="Run synthesis", polling=100
                    )
                at_ms = (time.time() + CLICK_LEAD_S) * 1e3
                for pg, _ in group:
                    pg.evaluate(CLICK_AT_JS, ["Run synthesis", at_ms])  # type: ignore[attr-defined]
                while any(t.pressed is None for _, t in group):  # clicks arrived
                    time.sleep(0.005)
                arrived = [t.pressed for _, t in group]
                spread = max(arrived) - min(arrived)  # type: ignore[type-var, operator]
                cpu0, wall0 = _cpu_by_group(), time.perf_counter()
                trips: list[float] = []
                k = 0
                # Playwright's fill waits for animation frames, which only the
                # page in front gets: the idle client's page goes to the front
                idle_pg.bring_to_front()  # type: ignore[attr-defined]
                while any(t.done is None for _, t in group):
                    trips.append(_round_trip(idle_pg, idle.ui, k))
                    k += 1
                    time.sleep(0.1)
                _wait([t for _, t in group])
                wall = time.perf_counter() - wall0
                _say_cpu(cpu0, _cpu_by_group(), wall, f"{n} clients")
                times = sorted(t.seconds for _, t in group)
                same = all(t.det_q == ref_q for _, t in group)
                _say(
                    f"\n{n} clients pressing Run at once, {what_run} "
                    f"(repeat {r + 1} of {max(1, args.repeat)}; the clicks "
                    f"arrived within {1e3 * spread:.0f} ms):"
                )
                for i, (_, t) in enumerate(group):
                    _say(
                        f"  client {i + 1}: the proof's verdict "
                        f"{t.stage('on_proof'):6.2f} s (ratio "
                        f"{t.stage('on_proof') / single_of['on_proof']:5.2f}), final "
                        f"verdict {t.stage('on_verified'):6.2f} s (ratio "
                        f"{t.stage('on_verified') / single_of['on_verified']:5.2f}), "
                        f"job done {t.seconds:6.2f} s (ratio "
                        f"{t.seconds / single:5.2f}) ({t.verdict})"
                    )
                pooled = summary.setdefault(key_run, {"trips": [], "worst": []})
                worsts = []
                for key, what in (
                    ("on_proof", "the proof's verdict"),
                    ("on_verified", "final verdict"),
                ):
                    worst_k = max(t.stage(key) for _, t in group) / single_of[key]
                    worsts.append(worst_k)
                    _say(
                        f"  worst ratio, {what}: {worst_k:.2f} "
                        f"(goal <= {VERDICT_GOAL:g})"
                    )
                pooled["worst"].append(tuple(worsts))
                pooled["trips"].extend(trips)
                worst = times[-1] / single
                _say(
                    f"  worst ratio, job done: {worst:.2f}, mean "
                    f"{statistics.mean(times) / single:.2f}; sequential would end "
                    f"at {n * single:.1f} s, the last ended at {times[-1]:.1f} s"
                )
                _say(f"  every det Q equal to the single client's: {same}")
                _say(
                    f"  idle round trip meanwhile: {_quantiles(trips)} "
                    f"(goal p95 < {1e3 * ROUND_TRIP_GOAL_S:.0f} ms)"
                )
            _say("\nover the repeats (each ratio against the single-client median):")
            for (n, what_run), pooled in summary.items():
                proof = [w[0] for w in pooled["worst"]]
                final = [w[1] for w in pooled["worst"]]
                _say(
                    f"  {n} clients, {what_run}: worst ratio per repeat, the "
                    f"proof's verdict {', '.join(f'{v:.2f}' for v in proof)}; final "
                    f"verdict {', '.join(f'{v:.2f}' for v in final)} (goal <= "
                    f"{VERDICT_GOAL:g}); the idle round trip over all repeats: "
                    f"{_quantiles(pooled['trips'])} (goal p95 < "
                    f"{1e3 * ROUND_TRIP_GOAL_S:.0f} ms)"
                )
            br.close()
    finally:
        st.stop()


if __name__ == "__main__":
    main()
