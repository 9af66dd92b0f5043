"""A project store folder that never loses work.

Saves are atomic (temporary file in the same folder, fsync, rename, fsync of
the folder) and the previous versions are kept (the last 10) under
``.history/<name>/``. Names are sanitised and every path stays inside the
store. ``Autosaver`` debounces saves after each change.
"""

from __future__ import annotations

import json
import math
import os
import re
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

from tsstudio.errors import SpecError
from tsstudio.storage.schema import (
    MAX_PROJECT_BYTES,
    Project,
    decode_project,
    encode_project,
)

__all__ = [
    "Autosaver",
    "Store",
    "atomic_write",
    "default_store_dir",
    "sanitize_name",
    "write_csv",
    "write_json",
]

SUFFIX = ".tsproj.json"
KEEP = 10
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _.\-]{0,63}$")
_RESERVED = {
    "con",
    "prn",
    "aux",
    "nul",
    *(f"com{i}" for i in range(1, 10)),
    *(f"lpt{i}" for i in range(1, 10)),
}


def default_store_dir() -> Path:
    """The user's data directory: $XDG_DATA_HOME/tsstudio or ~/.local/share/tsstudio."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "tsstudio" / "projects"


def sanitize_name(name: str) -> str:
    """A project name that is safe as a file name, or SpecError saying why not."""
    if not isinstance(name, str):
        raise SpecError("project name: must be a string")
    n = name.strip()
    if not _NAME.match(n) or n.endswith(".") or ".." in n:
        raise SpecError(
            f"project name {name!r}: use 1-64 letters, digits, space, _ . - "
            "(starting with a letter or digit, no '..', not ending with '.')"
        )
    if n.split(".")[0].lower() in _RESERVED:
        raise SpecError(f"project name {name!r}: reserved by the operating system")
    return n


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that a crash leaves the old or the new file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)  # a refused write leaves nothing behind
        raise
    _fsync_dir(path.parent)


def _finite(obj: object) -> object:
    """``obj`` with every non-finite float replaced by None (dicts, lists, tuples)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def write_json(path: str | Path, obj: object) -> Path:
    """Write ``obj`` as indented JSON atomically (``atomic_write``), making the folder.

    Strict JSON: a NaN or an infinity is written as null (Python's default would
    write the tokens NaN / Infinity, which other readers, jq or a browser's
    JSON.parse, refuse). Raises OSError as the file system reports it (callers
    name their field).
    """
    out = Path(path)
    try:
        text = json.dumps(obj, indent=1, allow_nan=False)
    except ValueError:
        text = json.dumps(_finite(obj), indent=1, allow_nan=False)
    data = text.encode()
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, data)
    return out


def write_csv(
    path: str | Path, columns: Sequence[str], rows: Iterable[Mapping[str, object]]
) -> Path:
    """Write ``rows`` (dicts keyed by ``columns``) as CSV with a header, atomically.

    None and NaN are written as empty cells; floats with full precision (repr).
    Raises OSError as the file system reports it (callers name their field).
    """
    import csv
    import io
    import math

    def cell(v: object) -> object:
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return ""
        return repr(v) if isinstance(v, float) else v

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(columns))
    for r in rows:
        w.writerow([cell(r.get(c)) for c in columns])
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, buf.getvalue().encode())
    return out


class Store:
    """Projects as files in one folder; every path is confined to it."""

    def __init__(
        self, root: str | Path | None = None, max_bytes: int = MAX_PROJECT_BYTES
    ) -> None:
        self.root = Path(root) if root is not None else default_store_dir()
        self.root.mkdir(parents=True, exist_ok=True)
        self.root = self.root.resolve()
        self.max_bytes = max_bytes
        self._lock = threading.Lock()

    def _path(self, name: str) -> Path:
        n = sanitize_name(name)
        p = (self.root / f"{n}{SUFFIX}").resolve()
        if p.parent != self.root:
            raise SpecError(f"project name {name!r}: leaves the project store")
        return p

    def _history(self, name: str) -> Path:
        h = (self.root / ".history" / sanitize_name(name)).resolve()
        if h.parent.parent != self.root:
            raise SpecError(f"project name {name!r}: leaves the project store")
        return h

    def names(self) -> list[str]:
        """Saved projects, most recently changed first (the 'recent' list)."""
        files = [p for p in self.root.glob(f"*{SUFFIX}") if p.is_file()]
        files.sort(key=lambda p: p.stat().st_mtime_ns, reverse=True)
        return [p.name[: -len(SUFFIX)] for p in files]

    def exists(self, name: str) -> bool:
        return self._path(name).is_file()

    def save(self, name: str, project: Project) -> Path:
        """Atomic save; the version it replaces goes to the history (last 10 kept)."""
        data = encode_project(project)
        if len(data) > self.max_bytes:
            raise SpecError(
                f"project {name!r}: {len(data)} bytes; the store's limit is "
                f"{self.max_bytes} bytes (remove stored traces or designs)"
            )
        path = self._path(name)
        with self._lock:
            if path.is_file():
                hist = self._history(name)
                hist.mkdir(parents=True, exist_ok=True)
                stamp = f"{time.time_ns():020d}"
                atomic_write(hist / f"{stamp}{SUFFIX}", path.read_bytes())
                old = sorted(hist.glob(f"*{SUFFIX}"))
                for p in old[:-KEEP]:
                    p.unlink(missing_ok=True)
            atomic_write(path, data)
        return path

    def import_bytes(self, name: str, data: bytes) -> Project:
        """An uploaded project file: decoded and checked first, saved only if valid."""
        if len(data) > self.max_bytes:
            raise SpecError(
                f"upload {name!r}: {len(data)} bytes; the store's limit is "
                f"{self.max_bytes} bytes"
            )
        project = decode_project(data, where=f"upload {name!r}")
        try:
            # ranges, shapes and the plant, as the CLI (imported here: the store
            # itself needs only the schema, so a saving process starts fast)
            from tsstudio.storage.validate import project_to_spec

            project_to_spec(project)
        except RecursionError:
            raise SpecError(f"upload {name!r}: nested too deeply") from None
        self.save(name, project)
        return project

    def load(self, name: str) -> Project:
        path = self._path(name)
        if not path.is_file():
            raise SpecError(f"project {name!r}: not in the store ({self.root})")
        size = path.stat().st_size
        if size > self.max_bytes:
            raise SpecError(f"project {name!r}: {size} bytes exceeds the store's limit")
        return decode_project(path.read_bytes(), where=f"project {name!r}")

    def versions(self, name: str) -> list[Path]:
        """Earlier versions of a project, oldest first."""
        hist = self._history(name)
        return sorted(hist.glob(f"*{SUFFIX}")) if hist.is_dir() else []

    def load_version(self, name: str, index: int = -1) -> Project:
        vs = self.versions(name)
        if not vs:
            raise SpecError(f"project {name!r}: no earlier version")
        if not -len(vs) <= index < len(vs):
            raise SpecError(
                f"project {name!r}: version {index} asked for, "
                f"{len(vs)} earlier versions kept"
            )
        return decode_project(vs[index].read_bytes(), where=f"project {name!r}")

    def rename(self, old: str, new: str) -> None:
        src, dst = self._path(old), self._path(new)
        if not src.is_file():
            raise SpecError(f"project {old!r}: not in the store")
        if dst.exists():
            raise SpecError(f"project {new!r}: already exists")
        with self._lock:
            h_old, h_new = self._history(old), self._history(new)
            try:
                # the history first: a target name whose history survived a
                # delete keeps it, merged with this project's (versions are named
                # by time, so nothing is overwritten); then the file itself
                if h_old.is_dir():
                    h_new.mkdir(parents=True, exist_ok=True)
                    for f in sorted(h_old.iterdir()):
                        target = h_new / f.name
                        if target.exists():
                            target = h_new / f"{f.stem}-{old}{f.suffix}"
                        os.replace(f, target)
                    h_old.rmdir()
                    _fsync_dir(h_new)
                os.replace(src, dst)
                _fsync_dir(self.root)
            except OSError as err:
                raise SpecError(
                    f"rename {old!r} -> {new!r}: the store could not move it "
                    f"({err.strerror}); the project is still under {old!r}"
                    if src.exists()
                    else f"rename {old!r} -> {new!r}: {err.strerror}"
                ) from None

    def delete(self, name: str) -> None:
        """Delete a project; its last version stays in the history."""
        path = self._path(name)
        if not path.is_file():
            raise SpecError(f"project {name!r}: not in the store")
        with self._lock:
            hist = self._history(name)
            hist.mkdir(parents=True, exist_ok=True)
            atomic_write(hist / f"{time.time_ns():020d}{SUFFIX}", path.read_bytes())
            path.unlink()
            _fsync_dir(self.root)


class Autosaver:
    """Debounced saves: ``touch()`` after each change, one save ``delay`` s later."""

    def __init__(self, save: Callable[[], None], delay: float = 1.0) -> None:
        self._save = save
        self.delay = delay
        self._timer: threading.Timer | None = None
        self._lock = threading.Lock()
        self.saves = 0
        self.error: Exception | None = None

    def touch(self) -> None:
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
            self._timer = threading.Timer(self.delay, self._fire)
            self._timer.daemon = True
            self._timer.start()

    def _fire(self) -> None:
        try:
            self._save()
            self.saves += 1
            self.error = None
        except Exception as err:  # kept for the GUI to show; nothing lost
            self.error = err

    def flush(self) -> None:
        with self._lock:
            t, self._timer = self._timer, None
        if t is not None:
            t.cancel()
            self._fire()
