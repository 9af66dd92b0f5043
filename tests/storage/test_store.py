"""The project store: atomic saves, history, names, confinement, crashes, autosave."""

import math
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tsstudio.errors import SpecError
from tsstudio.storage.schema import Project, decode_project, encode_project
from tsstudio.storage.store import KEEP, Autosaver, Store, sanitize_name


def _project(k: int, pad: int = 0) -> Project:
    return Project(
        schema_version=2, title=f"gen {k}", note="x" * pad, preset="pendulum/exp-1"
    )


def test_save_load_and_history(tmp_path):
    st = Store(tmp_path)
    for k in range(15):
        st.save("demo", _project(k))
    assert st.load("demo").title == "gen 14"
    vs = st.versions("demo")
    assert len(vs) == KEEP
    assert st.load_version("demo", -1).title == "gen 13"
    assert st.load_version("demo", 0).title == "gen 4"
    assert st.names() == ["demo"]


def test_rename_and_delete_keep_history(tmp_path):
    st = Store(tmp_path)
    st.save("a", _project(1))
    st.save("a", _project(2))
    st.rename("a", "b")
    assert st.names() == ["b"] and st.load("b").title == "gen 2"
    assert st.load_version("b").title == "gen 1"
    st.save("c", _project(3))
    with pytest.raises(SpecError, match="already exists"):
        st.rename("b", "c")
    st.delete("c")
    st.delete("b")
    assert "b" not in st.names()
    assert st.load_version("b").title == "gen 2"  # recoverable


def test_rename_onto_a_name_whose_history_survived_a_delete(tmp_path):
    # issue 9: the file moved, the history stayed behind, OSError shown raw
    st = Store(tmp_path)
    st.save("old", _project(1))
    st.delete("old")  # "old"'s last version stays in its history
    st.save("new", _project(2))
    st.save("new", _project(3))
    st.rename("new", "old")
    assert st.names() == ["old"] and st.load("old").title == "gen 3"
    titles = sorted(st.load_version("old", k).title for k in range(2))
    assert titles == ["gen 1", "gen 2"]  # both histories kept
    with pytest.raises(SpecError, match="2 earlier versions"):
        st.load_version("old", 2)
    assert not (st.root / ".history" / "new").exists()


@pytest.mark.parametrize(
    "bad",
    [
        "../evil",
        "..",
        ".hidden",
        "a/b",
        "a\\b",
        "/etc/passwd",
        "",
        " ",
        "x" * 65,
        "CON",
        "nul.json",
        "com1",
        "LPT9",
        "a..b",
        "end.",
        "\x00",
        "tab\there",
    ],
)
def test_bad_names_are_refused(tmp_path, bad):
    st = Store(tmp_path)
    with pytest.raises(SpecError, match="project name"):
        st.save(bad, _project(0))
    assert list(tmp_path.iterdir()) == []  # nothing written anywhere


def test_good_names(tmp_path):
    assert sanitize_name(" Pendulum exp-1 v2.0 ") == "Pendulum exp-1 v2.0"
    st = Store(tmp_path)
    st.save("Pendulum exp-1 v2.0", _project(0))
    assert (tmp_path / "Pendulum exp-1 v2.0.tsproj.json").is_file()


def test_size_limit(tmp_path):
    st = Store(tmp_path, max_bytes=10_000)
    with pytest.raises(SpecError, match="limit is 10000 bytes"):
        st.save("big", _project(0, pad=20_000))
    assert not st.exists("big")
    with pytest.raises(SpecError, match="limit"):
        st.import_bytes("up", b" " * 20_000)


def test_import_refuses_bad_uploads_and_keeps_the_store(tmp_path):
    st = Store(tmp_path)
    st.save("demo", _project(1))
    before = (tmp_path / "demo.tsproj.json").read_bytes()
    with pytest.raises(SpecError):
        st.import_bytes("demo", b'{"schema_version": 2, "bogus": 1}')
    assert (tmp_path / "demo.tsproj.json").read_bytes() == before
    p = st.import_bytes("demo", encode_project(_project(2)))
    assert p.title == "gen 2" and st.load_version("demo").title == "gen 1"


def test_autosave_is_debounced(tmp_path):
    st = Store(tmp_path)
    counter = {"k": 0}

    def save():
        counter["k"] += 1
        st.save("auto", _project(counter["k"]))

    a = Autosaver(save, delay=0.2)
    for _ in range(20):
        a.touch()
        time.sleep(0.01)
    time.sleep(0.5)
    assert a.saves == 1 and st.load("auto").title == "gen 1"
    a.touch()
    a.flush()
    assert a.saves == 2


CHILD = textwrap.dedent(
    """
    import sys
    from tsstudio.storage.schema import Project
    from tsstudio.storage.store import Store
    st = Store(sys.argv[1])
    k = int(sys.argv[2])
    print("ready", flush=True)
    while True:
        k += 1
        p = Project(schema_version=2, title=f"gen {k}", note="x" * 400_000)
        st.save("crash", p)
    """
)


def test_saves_killed_at_random_moments_never_lose_the_project(tmp_path):
    # issue 5: 100 saves killed with SIGKILL; the project loads every time,
    # as the old or the new version
    st = Store(tmp_path)
    st.save("crash", _project(0, pad=400_000))
    rng = random.Random(5)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    last = 0
    for _ in range(100):
        proc = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(tmp_path), str(last)],
            stdout=subprocess.PIPE,
            env=env,
        )
        assert proc.stdout.readline().strip() == b"ready"
        time.sleep(rng.uniform(0.0, 0.03))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        p = decode_project((tmp_path / "crash.tsproj.json").read_bytes())
        k = int(p.title.split()[1])
        assert k >= last  # never older than what was there
        last = k
    assert last > 0
    for v in st.versions("crash"):
        decode_project(v.read_bytes())  # the history is intact too


def test_a_failed_atomic_write_leaves_no_temp_file(tmp_path):
    from tsstudio.storage.store import atomic_write, write_json

    target = tmp_path / "taken"
    target.mkdir()  # os.replace onto a folder fails after the data is written
    with pytest.raises(OSError):
        atomic_write(target, b"data")
    assert [p.name for p in tmp_path.iterdir()] == ["taken"]
    assert list(target.iterdir()) == []
    # strict JSON: NaN and infinities are written as null
    out = write_json(tmp_path / "n.json", {"a": float("nan"), "b": [1.0, -math.inf]})
    text = out.read_text().replace(" ", "").replace("\n", "")
    assert text == '{"a":null,"b":[1.0,null]}'
