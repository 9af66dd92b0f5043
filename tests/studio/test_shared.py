"""jobs.Shared: identical jobs in flight are computed once; each caller gets
every message, the progress and the result; a cancelled caller leaves, and the
job stops only when every caller has left."""

from __future__ import annotations

import threading

import pytest

from tests.helpers import wait_for
from tsstudio.jobs import Cancelled, Shared


class _Work:
    """A job that tells "solved", then waits for ``go``, then tells "proof"."""

    def __init__(self) -> None:
        self.calls = 0
        self.go = threading.Event()
        self.stopped = threading.Event()

    def __call__(self, progress, tell):  # noqa: ANN001, ANN204
        self.calls += 1
        tell("solved", (1.0,))
        try:
            while not self.go.wait(0.01):
                progress("working", 0.5)
        except Cancelled:
            self.stopped.set()
            raise
        tell("proof", (2.0, "p"))
        return {"det_Q": 3.0}


def _caller(shared, key, work, cancel=None):  # noqa: ANN001, ANN202
    out: dict = {"told": [], "phases": []}

    def progress(phase: str, frac: float) -> None:
        out["phases"].append(phase)
        if cancel is not None and cancel.is_set():
            raise Cancelled("caller")

    def body() -> None:
        try:
            out["result"] = shared.run(
                key, work, progress, lambda k, a: out["told"].append((k, a)), 0.01
            )
        except BaseException as e:  # noqa: BLE001 - checked below
            out["error"] = e

    t = threading.Thread(target=body, daemon=True)
    t.start()
    return t, out


def test_equal_keys_run_once_and_every_caller_gets_every_message():
    shared, work = Shared(), _Work()
    ta, a = _caller(shared, "k", work)
    wait_for(lambda: a["told"], 10)  # the first caller has seen "solved"
    tb, b = _caller(shared, "k", work)  # joins late: "solved" is replayed
    wait_for(lambda: shared.followers("k") == 2 and b["told"], 10)
    other = _Work()
    tc, c = _caller(shared, "other", other)  # another key: its own job
    wait_for(lambda: c["told"], 10)
    work.go.set()
    for t in (ta, tb):
        t.join(10)
    assert work.calls == 1
    want = [("solved", (1.0,)), ("proof", (2.0, "p"))]
    assert a["told"] == want and b["told"] == want
    assert a["result"] is b["result"] and a["result"] == {"det_Q": 3.0}
    assert "working" in a["phases"] and "working" in b["phases"]
    assert shared.followers("k") == 0
    assert shared.followers("other") == 1 and "result" not in c  # still working
    assert shared.running == 1 and other.calls == 1
    # a finished result is not kept: the same key computes again
    work.go.clear()
    td, d = _caller(shared, "k", work)
    wait_for(lambda: d["told"], 10)
    work.go.set()
    td.join(10)
    assert work.calls == 2 and d["result"] == {"det_Q": 3.0}
    other.go.set()
    tc.join(10)
    assert c["result"] == {"det_Q": 3.0} and shared.running == 0


def test_a_cancelled_caller_leaves_and_the_last_one_stops_the_job():
    shared, work = Shared(), _Work()
    stop_a, stop_b = threading.Event(), threading.Event()
    ta, a = _caller(shared, "k", work, stop_a)
    tb, b = _caller(shared, "k", work, stop_b)
    wait_for(lambda: shared.followers("k") == 2, 10)
    stop_a.set()
    ta.join(10)
    assert isinstance(a["error"], Cancelled)
    assert shared.followers("k") == 1 and not work.stopped.is_set()
    stop_b.set()
    tb.join(10)
    assert isinstance(b["error"], Cancelled)
    wait_for(work.stopped.is_set, 10)  # the job stopped at its next checkpoint
    assert shared.running == 0
    # a new call starts a new job (not the stopped one's error)
    work.go.set()
    tc, c = _caller(shared, "k", work)
    tc.join(10)
    assert c["result"] == {"det_Q": 3.0} and work.calls == 2


def test_an_error_reaches_every_caller():
    shared = Shared()
    started = threading.Event()
    release = threading.Event()

    def bad(progress, tell):  # noqa: ANN001, ANN202
        started.set()
        release.wait(10)
        raise ValueError("u_max[0] = -3: must be in (0, inf)")

    ta, a = _caller(shared, "k", bad)
    started.wait(10)
    tb, b = _caller(shared, "k", bad)
    wait_for(lambda: shared.followers("k") == 2, 10)
    release.set()
    for t in (ta, tb):
        t.join(10)
    for out in (a, b):
        with pytest.raises(ValueError, match="u_max"):
            raise out["error"]
