"""Batch work on both cores by forked worker processes (scripts and workers only).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tsstudio.arrays import Array

__all__ = ["run_forked"]

_FAILED = b"TSSTUDIO-WORKER-FAILED\n"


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
