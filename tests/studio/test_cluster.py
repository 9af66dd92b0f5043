"""tsstudio.cluster and the one dispatch of batch work (sim/parallel.map_parts).

One LocalCluster of 2 worker processes for the module: map_parts on it gives the
serial result, a worker's exception text reaches the caller, a task may fan out
from inside a worker, and the Monte-Carlo verification is the same on the
cluster as in this process.
"""

import numpy as np
import pytest

from tsstudio import cluster
from tsstudio.presets import get_preset
from tsstudio.sim.parallel import map_parts, width
from tsstudio.synthesis.pipeline import synthesize


@pytest.fixture(scope="module")
def client():
    c = cluster.connect(n_workers=2)
    yield c
    cluster.close(c)


def _parts() -> list[np.ndarray]:
    return np.array_split(np.arange(23, dtype=float), 4)


def test_map_parts_on_the_cluster_is_the_serial_result(client):
    scale = np.array([2.0, -1.0])  # a closure: travels by cloudpickle

    def fn(p: np.ndarray) -> np.ndarray:
        return np.outer(scale, np.sin(p))

    serial = [fn(p) for p in _parts()]
    seen: list[int] = []
    done: list[float] = []

    def parent(p: np.ndarray) -> np.ndarray:
        seen.append(len(p))
        return fn(p)

    with cluster.use(client):
        assert cluster.current() is client and width(2) == 2 and width(3) == 3
        out = map_parts(fn, _parts(), parent=parent, progress=done.append)
    # from a client process every part runs on the cluster: the caller's
    # threads stay free (parent is not called), progress comes as parts finish
    assert seen == [] and done == [0.25, 0.5, 0.75, 1.0]
    assert len(out) == 4
    for a, b in zip(out, serial, strict=True):
        np.testing.assert_array_equal(a, b)
    assert cluster.current() is None


def test_a_dask_workers_error_text_reaches_the_caller(client):
    def boom(part: np.ndarray) -> np.ndarray:
        if part[0] >= 5:
            raise ValueError(f"part starting at {part[0]} is cursed")
        return part

    with (
        cluster.use(client),
        pytest.raises(
            RuntimeError,
            match="a dask worker failed: ValueError: part starting at 5 is cursed",
        ),
    ):
        map_parts(boom, [np.arange(0, 5), np.arange(5, 10)])


def test_a_task_fans_out_from_inside_a_worker(client):
    def inner(q: np.ndarray) -> np.ndarray:
        return q**2

    def outer(p: np.ndarray) -> np.ndarray:
        assert cluster.in_worker() and cluster.current() is not None
        # inside a task the first part runs in the task itself (through parent)
        return np.concatenate(
            map_parts(inner, np.array_split(p, 3), parent=lambda q: q**2 + 0.0)
        )

    futs = [
        client.submit(outer, np.arange(4 * k, 4 * k + 6), pure=False) for k in (0, 1)
    ]
    got = [f.result() for f in futs]
    assert [g.tolist() for g in got] == [
        (np.arange(0, 6) ** 2).tolist(),
        (np.arange(4, 10) ** 2).tolist(),
    ]
    assert got[0].dtype == float  # the parent's part (float) joined the others


def test_a_tasks_other_parts_go_to_the_other_worker(client):
    """Inside a task parts[0] runs in the task; the rest must not queue behind it
    on the task's own worker (placed there they waited for parts[0]: up to 3 s of
    exp-1's Monte-Carlo, measured)."""

    def port() -> np.ndarray:
        from distributed import get_worker

        return np.array([float(get_worker().address.rsplit(":", 1)[1])])

    def outer(p: np.ndarray) -> np.ndarray:
        here = port()
        rest = map_parts(lambda q: port(), [p, p], parent=lambda q: here)
        return np.concatenate([here, *rest])

    for addr in sorted(client.scheduler_info()["workers"]):
        got = client.submit(outer, np.zeros(1), pure=False, workers=[addr]).result()
        assert got[0] == float(addr.rsplit(":", 1)[1])
        assert got[1] == got[0]  # parts[0]: in the task
        assert got[2] != got[0]  # parts[1]: on the other worker


def test_monte_carlo_on_the_cluster_equals_in_process(client):
    spec = get_preset("textbook/ex-3.2.2").spec.replace(mc_runs=120, samples=2000)
    with cluster.use(None):
        here = synthesize(spec)
    with cluster.use(client):
        there = synthesize(spec)
    a, b = here.verification, there.verification
    assert a.mc_runs == b.mc_runs == 120
    assert a.mc_details == b.mc_details
    assert a.verdict == b.verdict == "certified"
    assert a.mc_violations == b.mc_violations == 0


def test_use_nests_and_set_client_is_the_default(client):
    assert cluster.current() is None
    cluster.set_client(client)
    try:
        assert cluster.current() is client
        with cluster.use(None):
            assert cluster.current() is None  # keeps the work in this process
            with cluster.use(client):
                assert cluster.current() is client
            assert cluster.current() is None
        assert cluster.current() is client
    finally:
        cluster.set_client(None)
    assert cluster.current() is None
    assert cluster.worker_count(client) == 2


def test_an_unreachable_scheduler_is_one_line_naming_the_option(monkeypatch):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(cluster.ClusterError, match=r"^--scheduler tcp://127\.0\.0\.1:9"):
        cluster.connect("tcp://127.0.0.1:9")
    with pytest.raises(cluster.ClusterError, match="--scheduler"):
        cluster.connect("  ")


@pytest.mark.parametrize("address", ["bogus", "host:notaport", "127.0.0.1:99999", "tcp://h:"])
def test_a_malformed_scheduler_address_is_refused_at_once(address):
    with pytest.raises(cluster.ClusterError, match=r"not an address; use tcp://host:port"):
        cluster.connect(address)


def test_a_cli_with_a_dead_scheduler_exits_in_one_line_without_traceback():
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "tsstudio.cli", "simulate", "pendulum/exp-1",
         "--scheduler", "tcp://127.0.0.1:1"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "tsstudio: error: --scheduler tcp://127.0.0.1:1: nothing answers at "
        "127.0.0.1:1 (Connection refused)"
    ]


def test_core_count_caps_this_machines_workers_at_its_cores(client):
    import os

    cores = os.cpu_count() or 1
    assert cluster.core_count(client) == min(2, cores)

    class Fake:
        def nthreads(self) -> dict[str, int]:
            return {
                **{f"tcp://127.0.0.1:{4000 + k}": 1 for k in range(cores + 3)},
                "tcp://10.0.0.7:9000": 4,  # another machine: all its threads
                "tcp://10.0.0.8:9000": 2,
            }

    assert cluster.core_count(Fake()) == cores + 6
    with cluster.use(Fake()):
        assert width(1) == cores + 6


def test_lanes_split_the_workers_and_refuse_an_empty_lane():
    from tsstudio.compute import Lanes

    lanes = Lanes.split([2, 0, 1], 2)  # a LocalCluster's worker names
    assert lanes.checks == ("0", "1") and lanes.proof == ("2",)
    for bad in (0, 3):
        with pytest.raises(ValueError, match="at least one to the proofs"):
            Lanes.split([2, 0, 1], bad)

    class Fake:
        def scheduler_info(self, n_workers: int = 5) -> dict:
            assert n_workers == -1  # every worker, not the first five
            return {
                "workers": {
                    "tcp://127.0.0.1:7001": {"name": 0},
                    "tcp://127.0.0.1:7002": {"name": 2},
                    "tcp://127.0.0.1:7003": {"name": "x"},
                }
            }

    assert lanes.where(Fake(), "checks") == ["tcp://127.0.0.1:7001"]
    assert lanes.pin(Fake(), "proof") == {
        "workers": ["tcp://127.0.0.1:7002"],
        "allow_other_workers": True,
    }
    assert Lanes.split([5, 6], 1).pin(Fake(), "proof") == {}  # none alive


def test_batch_parts_stay_on_the_batch_lane(client):
    # cluster.batch_on: every part on the named worker, none elsewhere
    (a, b) = sorted(client.nthreads())

    def where(p: np.ndarray) -> np.ndarray:
        from distributed import get_worker

        return np.array([get_worker().address])

    with cluster.use(client), cluster.batch_on((b,)):
        got = map_parts(where, [np.arange(2)] * 4)
    assert [str(g[0]) for g in got] == [b] * 4
    with cluster.use(client):
        spread = {str(g[0]) for g in map_parts(where, [np.arange(2)] * 4)}
    assert spread == {a, b}


def _worker_environ() -> tuple[str | None, str | None]:
    import os

    return os.environ.get("MALLOC_TRIM_THRESHOLD_"), os.environ.get("OMP_NUM_THREADS")


def test_local_workers_keep_glibcs_own_malloc_thresholds(client):
    # dask's default MALLOC_TRIM_THRESHOLD_=65536 pins glibc's mmap threshold at
    # 128 KiB: the Monte-Carlo of 5000 runs then cost 3x the CPU (§14.12)
    import os

    assert "MALLOC_TRIM_THRESHOLD_" not in cluster.worker_environ()
    assert cluster.worker_environ()["OMP_NUM_THREADS"] == 1
    seen = client.run(_worker_environ)
    assert len(seen) == 2
    # not set by dask: absent, or what this process exports (inherited)
    inherited = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    assert all(v == (inherited, "1") for v in seen.values()), seen
