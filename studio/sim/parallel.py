"""The one dispatch of batch work: a dask cluster, forked workers, or this process.

``map_parts(fn, parts)`` is what Monte-Carlo batches, sampling and sweeps call:

1. a dask client is current (``tsstudio.cluster.current``: ``use`` /
   ``set_client``, or this code runs inside a dask worker's task, e.g. a sweep
   point that fans out): the parts go to the cluster as tasks (cloudpickle
   carries closures) and come back in order;
2. else, from a single-threaded process (the CLI without a cluster, scripts):
   forked children, ``run_forked``;
3. else (a multi-threaded server, where fork is unsafe): serially here.

``parent`` (default ``fn``) runs the first part in the calling process on
path 2, inside a worker's task on path 1 (the task's thread would idle
otherwise) and on path 3. From a client process (the studio's server, the CLI)
path 1 sends every part to the cluster: the caller's threads stay free, and
``progress`` receives the finished fraction as parts complete. A worker's
exception reaches the caller as a RuntimeError with its type and text.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from tsstudio.arrays import Array

__all__ = ["map_parts", "run_forked", "width"]

_FAILED = b"TSSTUDIO-WORKER-FAILED\n"


def _dask_client() -> tuple[Any, bool]:
    """(client, inside_a_worker_task): the cluster batch work goes to, or None.

    ``distributed`` is consulted only once something imported it (a cluster
    exists then), so plain runs stay free of it.
    """
    if "distributed" not in sys.modules:
        return None, False
    from tsstudio import cluster

    client = cluster.current()
    return client, client is not None and cluster.in_worker()


def width(default: int = 2) -> int:
    """How many parts a batch should be split into on the current dispatch path.

    The cluster's worker threads that can run at once (at least ``default``;
    ``cluster.core_count``) when a dask client is
    current (one part per thread: the batch kernels cost less per run on larger
    parts, measured 12 s against 7 s for exp-1's verification with twice as
    many parts); ``default`` in a
    single-threaded process (forked workers); 1 in a multi-threaded process
    without a cluster (serial: one part keeps the caller's progress over the
    whole batch).
    """
    client, _ = _dask_client()
    if client is not None:
        from tsstudio import cluster

        return max(int(default), cluster.core_count(client))
    if threading.active_count() == 1:
        return max(int(default), 1)
    return 1


def map_parts(
    fn: Callable[[Array], Array],
    parts: list[Array],
    parent: Callable[[Array], Array] | None = None,
    progress: Callable[[float], None] | None = None,
) -> list[Array]:
    """[fn(p) for p in parts], on a dask cluster, forked workers or here.

    Parameters
    ----------
    fn : callable
        One part -> its result; must pickle (cloudpickle) for the cluster path.
    parts : list of arrays
        The work, e.g. index ranges of a batch (``np.array_split``).
    parent : callable, optional
        Runs ``parts[0]`` instead of ``fn`` where that part runs in this process
        (e.g. with progress reports that cannot travel to another process); from
        a client process with a cluster, no part runs here and it is not called.
    progress : callable, optional
        The finished fraction of the parts, as parts complete on the cluster
        (from a client process; elsewhere ``parent`` reports).

    Returns
    -------
    list of arrays
        The results, in the order of ``parts``.

    Raises
    ------
    RuntimeError
        "a dask worker failed: <Type>: <text>" / "a forked worker failed: ..."
        when ``fn`` raises in another process; ``parent``'s own errors propagate
        unchanged.
    """
    parts = list(parts)
    if not parts:
        return []
    first = parent or fn
    if len(parts) == 1:
        return [first(parts[0])]
    client, in_worker = _dask_client()
    if client is not None:
        return _on_cluster(client, in_worker, fn, first, parts, progress)
    if threading.active_count() == 1:
        return run_forked(fn, parts, parent=parent)
    return [first(parts[0])] + [fn(p) for p in parts[1:]]


def _on_cluster(
    client: Any,
    in_worker: bool,
    fn: Callable[[Array], Array],
    first: Callable[[Array], Array],
    parts: list[Array],
    progress: Callable[[float], None] | None,
) -> list[Array]:
    """The parts as cluster tasks, in order; inside a worker parts[0] runs here."""
    if not in_worker:  # a client process: all on the cluster, this one waits
        futures = _spread(client, fn, parts)
        return _gather(client, futures, progress)
    from distributed import get_worker

    # parts[0] runs here: the others go to the other workers first (placed on
    # this one, a part would wait until parts[0] is done)
    futures = _spread(client, fn, parts[1:], last=get_worker().address)
    try:
        head = first(parts[0])
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    from distributed import rejoin, secede

    secede()  # free this task's slot while the others run (no deadlock)
    try:
        rest = _gather(client, futures, None)
    finally:
        rejoin()
    return [head, *rest]


def _spread(
    client: Any,
    fn: Callable[[Array], Array],
    parts: list[Array],
    last: str | None = None,
) -> list[Any]:
    """Submit the parts round-robin over the workers, the worker ``last`` last.

    Inside a ``cluster.batch_on`` block only its workers are used.
    Left to itself the scheduler puts tasks of unknown duration on one worker
    and only steals them later (measured: exp-1's verification took 12 s on two
    workers against 6.7 s on forked processes); a placement per part (other
    workers allowed) uses every worker from the start.
    """
    from tsstudio import cluster

    only = cluster.batch_workers()  # a batch lane (cluster.batch_on), or None
    addrs = sorted(client.scheduler_info().get("workers", {}) if only is None else only)
    if last in addrs:
        addrs = [a for a in addrs if a != last] + [last]
    if not addrs:
        return [client.submit(fn, p, pure=False) for p in parts]
    return [
        client.submit(fn, p, pure=False, **cluster.placed_on([addrs[k % len(addrs)]]))
        for k, p in enumerate(parts)
    ]


def _gather(
    client: Any, futures: list[Any], progress: Callable[[float], None] | None
) -> list[Array]:
    if progress is not None:
        from distributed import as_completed

        for done, _ in enumerate(as_completed(futures, loop=client.loop), 1):
            progress(done / len(futures))
    out = []
    for f in futures:
        try:
            out.append(f.result())
        except Exception as err:
            for g in futures:
                g.cancel()
            raise RuntimeError(
                f"a dask worker failed: {type(err).__name__}: {err}"
            ) from err
    return out


def run_forked(
    fn: Callable[[Array], Array],
    parts: list[Array],
    parent: Callable[[Array], Array] | None = None,
) -> list[Array]:
    """fn over parts, the first in this process and the others in forked children.

    ``parent`` (default ``fn``) runs the first part, e.g. with progress reports.

    For the batch paths of scripts and workers (CLI, benchmarks, sweeps), not for
    a multi-threaded server: results come back through pipes as .npy data.
    """
    import io
    import os

    children = []
    for part in parts[1:]:
        r, wfd = os.pipe()
        pid = os.fork()
        if pid == 0:  # child: compute, write, leave without cleanup handlers
            os.close(r)
            code = 0
            try:
                buf = io.BytesIO()
                np.save(buf, fn(part))
                payload = buf.getvalue()
            except BaseException as err:  # noqa: BLE001 - reported by the parent
                code = 1
                payload = _FAILED + f"{type(err).__name__}: {err}".encode()
            with os.fdopen(wfd, "wb") as fh:
                fh.write(payload)
            os._exit(code)
        os.close(wfd)
        children.append((pid, r))
    results = [(parent or fn)(parts[0])]
    for pid, r in children:
        with os.fdopen(r, "rb") as fh:
            data = fh.read()
        _, status = os.waitpid(pid, 0)
        if data.startswith(_FAILED):
            text = data[len(_FAILED) :].decode(errors="replace")
            raise RuntimeError(f"a forked worker failed: {text}")
        if status != 0 or not data:
            raise RuntimeError(f"a forked worker died (wait status {status})")
        results.append(np.load(io.BytesIO(data)))
    return results
