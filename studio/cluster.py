"""The dask.distributed cluster that runs the engine's batch work (issue 10).

Monte-Carlo batches, V' sampling and sweeps go through one dispatch,
``tsstudio.sim.parallel.map_parts``; it submits to the client made current here
(``use`` / ``set_client``), else works in this process. ``connect`` starts a
LocalCluster on 127.0.0.1 or joins a running scheduler (``--scheduler``).

``distributed`` is imported inside the functions only: ``import tsstudio.sim``
stays light and needs no cluster. A LocalCluster's workers are spawned
processes of this interpreter, so they import tsstudio from the same venv; a
script that calls ``connect()`` at import time needs the usual
``if __name__ == "__main__":`` guard (multiprocessing spawn re-imports it).
"""

from __future__ import annotations

import contextlib
import contextvars
import re
import sys
from collections.abc import Iterator
from typing import Any

__all__ = [
    "CONNECT_TIMEOUT_S",
    "ClusterError",
    "batch_on",
    "batch_workers",
    "close",
    "connect",
    "core_count",
    "current",
    "in_worker",
    "placed_on",
    "set_client",
    "use",
    "worker_count",
    "worker_environ",
]

CONNECT_TIMEOUT_S = 10.0
"""Seconds to reach a running scheduler before giving up."""

Client = Any
"""A ``distributed.Client`` (not imported here: the module stays light)."""

_UNSET = object()
_default: Client | None = None
"""The process-wide client (``set_client``): seen by every thread."""
_scoped: contextvars.ContextVar[object] = contextvars.ContextVar(
    "tsstudio_cluster_client", default=_UNSET
)
"""A ``use`` block's client: overrides the default in its own context."""
_batch: contextvars.ContextVar[tuple[str, ...] | None] = contextvars.ContextVar(
    "tsstudio_batch_workers", default=None
)
"""A ``batch_on`` block's workers: where its batch parts may run (None: any)."""


class ClusterError(RuntimeError):
    """The cluster could not be started or reached (one line for the user)."""


def connect(scheduler: str | None = None, n_workers: int = 2) -> Client:
    """A dask client: a new LocalCluster (``scheduler=None``) or a running one.

    Parameters
    ----------
    scheduler : str or None
        None starts a LocalCluster of ``n_workers`` processes with one thread
        each on 127.0.0.1 (the scheduler's http server on a free port, no
        worker dashboards), quiet logs. An address
        ("tcp://host:8786", "host:8786") joins that scheduler within
        ``CONNECT_TIMEOUT_S``.
    n_workers : int
        Worker processes of a new LocalCluster (>= 1).

    Raises
    ------
    ClusterError
        One line naming ``--scheduler`` when the scheduler cannot be reached,
        or the LocalCluster does not start.
    """
    import logging

    import dask
    from distributed import Client as _Client
    from distributed import LocalCluster

    # the scheduler of a LocalCluster runs in this process: its start/stop chatter
    # would reach the CLI's log handler; failures come back as exceptions
    logging.getLogger("distributed").setLevel(logging.CRITICAL)
    if scheduler is None:
        if int(n_workers) < 1:
            raise ValueError(f"n_workers = {n_workers}: must be >= 1")
        try:
            with dask.config.set({PRE_SPAWN: worker_environ()}):
                cluster = LocalCluster(
                    n_workers=int(n_workers),
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=":0",  # a free port (the scheduler's http)
                    worker_dashboard_address=None,
                    silence_logs=logging.CRITICAL,
                )
        except Exception as err:  # noqa: BLE001 - reported in one line
            raise ClusterError(
                f"could not start a local dask cluster ({type(err).__name__}: {err})"
            ) from err
        client = _Client(cluster, set_as_default=False)
        # the workers import the solvers (cvxpy, clarabel: seconds) now, in the
        # background, instead of on the first task
        with contextlib.suppress(Exception):
            client.run(_import_engine, wait=False)
        return client
    address = str(scheduler).strip()
    if not address:
        raise ClusterError("--scheduler: empty address; use e.g. tcp://host:8786")
    _reachable(address)
    try:
        return _Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except Exception as err:  # noqa: BLE001 - OSError, TimeoutError, ValueError...
        raise ClusterError(
            f"--scheduler {address}: no dask scheduler reachable within "
            f"{CONNECT_TIMEOUT_S:g} s ({type(err).__name__})"
        ) from err


PRE_SPAWN = "distributed.nanny.pre-spawn-environ"
"""The dask setting whose variables a nanny sets before it spawns its worker."""


def worker_environ() -> dict[str, Any]:
    """dask's pre-spawn environment for a LocalCluster's workers, without
    ``MALLOC_TRIM_THRESHOLD_`` (dask sets 65536).

    Setting glibc's trim threshold at all also fixes its mmap threshold at
    128 KiB, so every batch array above it (a (5000, 5) state block is 200 KB)
    is a fresh mmap, page-faulted in and unmapped again: the exact-actuator
    Monte-Carlo of 5000 pendulum runs took 4.9-5.0 s of CPU in such a worker
    against 1.7-1.8 s with glibc's own (dynamic) thresholds (docs/decisions.md
    §14.12). The thread limits (OMP/MKL/OPENBLAS = 1) stay.
    """
    import dask
    import distributed  # noqa: F401 - registers the distributed.* settings

    env = dict(dask.config.get(PRE_SPAWN, default={}) or {})
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    return env


_ADDRESS = re.compile(r"^(?:tcp://)?(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")
"""A scheduler address: tcp://host:port or host:port (an IPv6 host in brackets)."""


def _reachable(address: str) -> None:
    """ClusterError unless ``address`` is host:port and something listens there.

    Checked with a plain TCP connection before a dask Client is built: a Client
    that fails to connect is closed again at exit, which waits 20 s and prints a
    traceback.
    """
    import socket

    m = _ADDRESS.match(address)
    if m is None or not 0 < int(m.group(2)) < 65536:
        raise ClusterError(
            f"--scheduler {address}: not an address; use tcp://host:port or "
            "host:port (port 1-65535), e.g. tcp://127.0.0.1:8786"
        )
    host, port = m.group(1).strip("[]"), int(m.group(2))
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as err:
        raise ClusterError(
            f"--scheduler {address}: nothing answers at {host}:{port} "
            f"({err.strerror or type(err).__name__})"
        ) from None


def _import_engine() -> None:
    """The slow imports of a first design (seconds), done ahead on a worker."""
    import clarabel  # noqa: F401
    import cvxpy  # noqa: F401
    import scipy.linalg  # noqa: F401


def close(client: Client | None) -> None:
    """Close ``client`` and the LocalCluster it started (a running scheduler stays).

    Forgets it as the current client if it was one.
    """
    global _default
    if client is None:
        return
    if _default is client:
        _default = None
    cluster = getattr(client, "cluster", None)
    with contextlib.suppress(Exception):
        client.close()
    if cluster is not None:
        with contextlib.suppress(Exception):
            cluster.close()


def set_client(client: Client | None) -> None:
    """Make ``client`` the executor of this process's batch work (None: none).

    Process-wide: every thread (e.g. the studio's job threads) sees it, unless a
    ``use`` block in its context says otherwise.
    """
    global _default
    _default = client


@contextlib.contextmanager
def use(client: Client | None) -> Iterator[Client | None]:
    """Within the block, ``client`` (None: no cluster) runs the batch work.

    Scoped to the current context (thread / task); nests.
    """
    token = _scoped.set(client)
    try:
        yield client
    finally:
        _scoped.reset(token)


@contextlib.contextmanager
def batch_on(workers: tuple[str, ...] | None) -> Iterator[None]:
    """Within the block, batch parts (``map_parts``) run on ``workers`` only
    (addresses; None: on any worker). The studio keeps its proof lane free of
    the Monte-Carlo parts this way (``compute.Lanes``)."""
    token = _batch.set(None if workers is None else tuple(workers))
    try:
        yield
    finally:
        _batch.reset(token)


def batch_workers() -> tuple[str, ...] | None:
    """The ``batch_on`` block's workers, or None (any worker)."""
    return _batch.get()


def placed_on(workers: list[str] | tuple[str, ...] | None) -> dict[str, Any]:
    """``client.submit`` keywords that put a task on ``workers`` (addresses),
    other workers allowed: a task never waits for a worker that has gone (a
    restarted one comes back on another port). None or empty: anywhere."""
    if not workers:
        return {}
    return {"workers": list(workers), "allow_other_workers": True}


def current() -> Client | None:
    """The client batch work goes to, or None (work in this process).

    The ``use`` block's (``use(None)`` keeps the work here), else
    ``set_client``'s, else, inside a dask worker's task, a client of that
    worker's cluster (so a task may fan out), else None.
    """
    scoped = _scoped.get()
    if scoped is not _UNSET:
        return scoped  # type: ignore[return-value]
    if _default is not None:
        return _default
    if in_worker():
        from distributed import get_client

        return get_client()
    return None


def in_worker() -> bool:
    """This code runs inside a dask worker's task."""
    if "distributed" not in sys.modules:  # no cluster was ever touched here
        return False
    from distributed import get_worker

    try:
        get_worker()
    except ValueError:
        return False
    return True


_LOCAL_HOSTS = ("127.0.0.1", "localhost", "[::1]")


def core_count(client: Client) -> int:
    """Threads over all workers of the client's cluster that can run at once
    (>= 1): the workers on this machine (a LocalCluster: 127.0.0.1) count up to
    its cores, whatever their number (the studio starts more workers than cores
    so that a short job need not wait behind a long one; splitting a batch
    over more parts than cores only costs: the batch kernels cost less per run
    on larger parts)."""
    import os

    try:
        threads = client.nthreads()
    except Exception:  # noqa: BLE001 - a closing client: count one
        return 1
    local = sum(
        int(k)
        for addr, k in threads.items()
        if str(addr).split("://")[-1].rsplit(":", 1)[0] in _LOCAL_HOSTS
    )
    remote = sum(int(k) for k in threads.values()) - local
    return max(remote + min(local, os.cpu_count() or 1), 1)


def worker_count(client: Client) -> int:
    """Threads over all workers of the client's cluster (>= 1)."""
    try:
        n = sum(int(k) for k in client.nthreads().values())
    except Exception:  # noqa: BLE001 - a closing client: count one
        return 1
    return max(n, 1)
