"""Synthesis jobs started in the browser run in the studio's worker processes:
two clients' results come from worker pids (not the server's) and stay their
own, and Cancel frees the worker."""

from __future__ import annotations

import os
import re
import time

import pytest
from playwright.sync_api import expect

from tests.e2e.gui import open_tab, set_number, wait_ready
from tests.helpers import wait_for
from tsstudio.compute import Stages


def _open(browser, studio):  # noqa: ANN001, ANN202
    """A new browser client and its StudioUI on the server."""
    before = set(studio.uis)
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    pg = ctx.new_page()
    pg.set_default_timeout(30_000)
    pg.goto(f"http://127.0.0.1:{studio.port}/")
    wait_ready(pg)
    wait_for(lambda: set(studio.uis) - before, 30)
    (cid,) = set(studio.uis) - before
    return ctx, pg, studio.uis[cid]


def _settings(pg, alpha: str, mc_runs: str) -> None:  # noqa: ANN001
    open_tab(pg, "Design")
    set_number(pg, "alpha [1/s]", alpha)
    set_number(pg, "boundary samples", "1000")
    set_number(pg, "Monte-Carlo runs", mc_runs)


def _synthesis_tasks(client) -> list[str]:  # noqa: ANN001
    return [
        str(k)
        for keys in client.processing().values()
        for k in keys
        if str(k).startswith(
            ("tsstudio-synthesis", "tsstudio-proof", "tsstudio-checks")
        )
    ]


def test_two_clients_synthesise_on_workers_and_keep_their_results(browser, studio):
    assert studio.cluster is not None and studio.gate.slots >= 2
    (ca, a, ui_a), (cb, b, ui_b) = _open(browser, studio), _open(browser, studio)
    try:
        _settings(a, "1", "0")
        _settings(b, "2", "0")
        a.get_by_role("button", name="Run synthesis").click()
        b.get_by_role("button", name="Run synthesis").click()
        for pg in (a, b):
            pg.get_by_text("certified", exact=True).wait_for(timeout=50_000)
        runs = {}
        for ui, alpha in ((ui_a, 1.0), (ui_b, 2.0)):
            wait_for(lambda ui=ui: not ui.compute.jobs.busy(), 30)
            run = ui.compute.last_run
            assert run.pid != os.getpid() and run.worker.startswith("tcp://")
            d = ui.session.design
            assert d is run.design and d.alpha == alpha and d.spec.alpha == alpha
            assert d.verification.verdict == "certified" and d.loop is not None
            runs[alpha] = d.det_Q
        assert runs[1.0] > runs[2.0] > 0  # a faster decay: a smaller DA
        expect(a.get_by_text(re.compile(rf"det Q = {runs[1.0]:.6g}"))).to_have_count(1)
        expect(b.get_by_text(re.compile(rf"det Q = {runs[2.0]:.6g}"))).to_have_count(1)
        expect(a.get_by_text(re.compile(rf"det Q = {runs[2.0]:.6g}"))).to_have_count(0)
        assert ui_a.session.paths is not None and ui_a.session.paths.x.shape[1] > 0

        # Cancel while the worker verifies: the job ends, the worker's task too,
        # and the design shown before stays
        set_number(a, "Monte-Carlo runs", "200000")
        a.get_by_role("button", name="Run synthesis").click()
        a.get_by_text(re.compile(r"^verification")).first.wait_for(timeout=50_000)
        a.get_by_role("button", name="Cancel synthesis").click()
        a.get_by_text("Synthesis cancelled").first.wait_for(timeout=30_000)
        wait_for(lambda: not ui_a.compute.jobs.busy(), 30)
        assert ui_a.session.design.det_Q == pytest.approx(runs[1.0], rel=1e-12)
        wait_for(lambda: studio.gate.running == 0, 30)
        wait_for(lambda: not _synthesis_tasks(studio.cluster), 30)
    finally:
        ca.close()
        cb.close()


def test_the_gate_admits_jobs_first_come_first_served_and_lets_cancel_leave():
    import threading

    from tsstudio.jobs import Cancelled, FairGate

    gate = FairGate(1)
    order: list[int] = []
    release = threading.Event()
    lock = threading.Lock()

    def job(k: int, cancel: threading.Event | None = None) -> None:
        def waiting(ahead: int) -> None:
            if cancel is not None and cancel.is_set():
                raise Cancelled("job")

        try:
            with gate.slot(waiting, poll_s=0.01):
                with lock:
                    order.append(k)
                release.wait(10)
        except Cancelled:
            with lock:
                order.append(-k)

    stop3 = threading.Event()
    threads = []
    for k in range(1, 5):
        t = threading.Thread(target=job, args=(k, stop3 if k == 3 else None))
        t.start()
        threads.append(t)
        wait_for(lambda k=k: gate.running + gate.waiting == k, 10)
    assert order == [1] and gate.running == 1 and gate.waiting == 3
    stop3.set()  # job 3 is cancelled while it waits: it leaves the queue
    wait_for(lambda: -3 in order, 10)
    assert gate.waiting == 2 and gate.running == 1
    release.set()
    for t in threads:
        t.join(10)
    assert order == [1, -3, 2, 4]  # in the order they asked
    assert gate.running == 0 and gate.waiting == 0


def test_a_proof_is_told_while_the_checks_lane_is_full(studio):
    # issue 10: the studio's cluster has two lanes; a single design is solved
    # and proven on the proof lane at once, even with every checks slot held,
    # and its sampled checks wait their turn there (first come first served)
    import threading

    from tsstudio.compute import Compute, Lanes
    from tsstudio.session import Session

    lanes = studio.lanes
    assert isinstance(lanes, Lanes) and len(lanes.proof) == len(lanes.checks) == 2
    assert set(lanes.proof).isdisjoint(lanes.checks)
    assert studio.gate.slots == 2
    proof, checks = lanes.where(studio.cluster, "proof"), lanes.where(
        studio.cluster, "checks"
    )
    assert len(proof) == len(checks) == 2
    assert set(studio.cluster.nthreads()) == set(proof) | set(checks)
    release = threading.Event()
    held = threading.Barrier(3)

    def hold() -> None:
        with studio.gate.slot():
            held.wait(10)
            release.wait(60)

    holders = [threading.Thread(target=hold) for _ in range(2)]
    for t in holders:
        t.start()
    held.wait(10)  # both checks slots are taken
    session = Session("pendulum/exp-1", store=studio.store)
    session.spec = session.spec.replace(mc_runs=50, samples=2_000)
    compute = Compute(session, cluster=studio.cluster, gate=studio.gate, lanes=lanes)
    told: list[tuple[str, object]] = []
    stages = Stages(
        solved=lambda d: told.append(("solved", d)),
        proof=lambda d, pr: told.append(("proof", pr)),
        verified=lambda d: told.append(("verified", d)),
    )
    result: list[object] = []
    errors: list[BaseException] = []

    def body() -> None:
        try:
            result.append(compute.run_design(None, stages))
        except BaseException as e:  # noqa: BLE001 - reported by the assertion
            errors.append(e)

    job = threading.Thread(target=body)
    job.start()
    try:
        wait_for(lambda: [k for k, _ in told] == ["solved", "proof"], 60)
        assert told[1][1].verdict == "certified"
        time.sleep(0.5)
        assert studio.gate.waiting == 1  # the checks wait for a slot
        assert [k for k, _ in told] == ["solved", "proof"]
    finally:
        release.set()
        for t in holders:
            t.join(10)
    job.join(120)
    why = f"job alive: {job.is_alive()}, errors: {errors!r}"
    assert [k for k, _ in told] == ["solved", "proof", "verified"], why
    design = result[0]
    assert design.verification.verdict == "certified"
    assert design.verification.mc_runs == 50
    assert told[2][1].verification == design.verification
    run = compute.last_run
    assert run.worker in checks and run.pid != os.getpid()
    # the checks reuse the proof told (same margin and level), not a new one
    proof = told[1][1]
    assert design.verification.min_margin == proof.min_margin
    assert design.verification.certified_level == proof.certified_level


def test_a_restarted_worker_keeps_its_lane_and_no_job_waits_for_the_dead_one(studio):
    # review finding: tasks pinned to a dead worker's address waited forever;
    # the lanes hold worker names, which a restarted worker keeps
    import signal

    from tsstudio.compute import Compute
    from tsstudio.session import Session

    client, lanes = studio.cluster, studio.lanes
    victims = lanes.where(client, "checks")  # the whole lane
    for pid in client.run(os.getpid, workers=victims).values():
        os.kill(pid, signal.SIGKILL)
    wait_for(lambda: not set(victims) & set(lanes.where(client, "checks")), 60)
    wait_for(lambda: len(lanes.where(client, "checks")) == 2, 120)
    session = Session("pendulum/exp-1", store=studio.store)
    session.spec = session.spec.replace(mc_runs=30, samples=2_000)
    import threading

    for _ in range(2):  # on the restarted lane
        c = Compute(session, cluster=client, gate=studio.gate, lanes=lanes)
        out: list[object] = []
        t = threading.Thread(
            target=lambda c=c, out=out: out.append(c.run_design(None, Stages())),
            daemon=True,
        )
        t.start()
        t.join(120)  # a task waiting for the dead worker would never end
        assert out, "the synthesis did not end within 120 s"
        assert out[0].verification.verdict == "certified"
        assert c.last_run.worker in lanes.where(client, "checks")


def test_identical_designs_in_flight_are_computed_once_and_cancel_leaves(studio):
    # issue 10 (a class on one studio): sessions that press Run on the same
    # spec while it is in flight share its worker job; another spec has its
    # own; a cancelled session leaves without stopping the others' job
    import threading

    from tsstudio.compute import Compute
    from tsstudio.jobs import Cancelled, Shared
    from tsstudio.session import Session

    assert isinstance(studio.shared, Shared)
    spec = Session("pendulum/exp-1", store=studio.store).spec.replace(
        mc_runs=2000, samples=5_000
    )
    sessions = [Session("pendulum/exp-1", store=studio.store) for _ in range(4)]
    for s in sessions[:3]:
        s.spec = spec
    sessions[3].spec = spec.replace(alpha=2.0)  # another design
    computes = [
        Compute(
            s,
            cluster=studio.cluster,
            gate=studio.gate,
            lanes=studio.lanes,
            shared=studio.shared,
        )
        for s in sessions
    ]
    cancel = threading.Event()
    told: list[list[str]] = [[] for _ in computes]
    out: list[object] = [None] * len(computes)

    def body(i: int) -> None:
        def progress(phase: str, frac: float) -> None:
            if i == 2 and cancel.is_set():
                raise Cancelled("synthesis")

        stages = Stages(
            solved=lambda d: told[i].append("solved"),
            proof=lambda d, pr: told[i].append("proof"),
            verified=lambda d: told[i].append("verified"),
        )
        try:
            out[i] = computes[i].run_design(progress, stages)
        except BaseException as e:  # noqa: BLE001 - checked below
            out[i] = e

    threads = [threading.Thread(target=body, args=(i,), daemon=True) for i in range(4)]
    threads[0].start()
    wait_for(lambda: studio.shared.running >= 1, 30)
    for t in threads[1:]:
        t.start()
    wait_for(lambda: all("proof" in told[i] for i in range(3)), 60)
    cancel.set()  # session 2 leaves during the sampled checks
    for t in threads:
        t.join(120)
    assert isinstance(out[2], Cancelled)
    a, b, other = out[0], out[1], out[3]
    assert a is b  # one job's design, handed to both sessions
    assert computes[0].last_run is computes[1].last_run
    assert told[0] == told[1] == ["solved", "proof", "verified"]
    assert a.verification.verdict == "certified" and a.verification.mc_runs == 2000
    assert sessions[0].design is a and sessions[1].design is a
    assert sessions[2].design is None or sessions[2].design is not a
    assert other.alpha == 2.0 and other.det_Q < a.det_Q
    assert computes[3].last_run is not computes[0].last_run
    wait_for(lambda: studio.shared.running == 0, 30)
    wait_for(lambda: studio.gate.running == 0, 30)
