"""1000 malformed project files: exit code 2, one line, no traceback, store intact."""

import copy
import json
import random

import pytest

from tsstudio.cli import main
from tsstudio.errors import SpecError
from tsstudio.presets import get_preset
from tsstudio.session import Session
from tsstudio.storage.store import Store
from tsstudio.storage.validate import scenario_to_json, spec_to_json

POSITIVE = ("u_max", "udot_max", "tau", "samples", "mc_runs", "mc_t_end", "level_step")


def _valid() -> dict:
    p = get_preset("pendulum/exp-1")
    obj = spec_to_json(p.spec)
    obj["scenario"] = scenario_to_json(
        p.scenario, ("phi", "x", "x_dot", "phi_dot", "u")
    )
    obj["schema_version"] = 2
    return obj


def _leaves(obj, path=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _leaves(v, (*path, i))
    else:
        yield path, obj


def _set(obj, path, value):
    for k in path[:-1]:
        obj = obj[k]
    obj[path[-1]] = value


def _mutants(n: int, seed: int = 7):
    rng = random.Random(seed)
    base = _valid()
    text = json.dumps(base)
    leaves = [(p, v) for p, v in _leaves(base) if v is not None]
    kinds = [
        "truncate",
        "type",
        "negative",
        "huge",
        "nan",
        "nest",
        "version",
        "unknown",
    ]
    for k in range(n):
        kind = kinds[k % len(kinds)]
        obj = copy.deepcopy(base)
        if kind == "truncate":
            yield kind, text[: rng.randrange(1, len(text) - 1)]
            continue
        if kind == "type":
            path, v = rng.choice(leaves)
            if isinstance(v, bool):
                new = "yes"
            elif isinstance(v, int | float):
                new = rng.choice(["abc", {"a": 1}, [1, "x"], True])
            else:
                new = rng.choice([12345, {"a": 1}, True, -1.5])
            _set(obj, path, new)
        elif kind == "negative":
            field = rng.choice(POSITIVE)
            v = obj["design"][field]
            obj["design"][field] = (
                [-abs(x) - 1 for x in v] if isinstance(v, list) else -abs(v) - 1
            )
        elif kind == "huge":
            yield (
                kind,
                text.replace('"alpha": 1.4', '"alpha": 1e999', 1)
                if k % 2
                else text.replace('"u_max": [16.0]', '"u_max": [1e400]', 1),
            )
            continue
        elif kind == "nan":
            yield (
                kind,
                text.replace(
                    "[16.0]", rng.choice(["[NaN]", "[Infinity]", "[-Infinity]"]), 1
                ),
            )
            continue
        elif kind == "nest":
            depth = rng.choice([70, 500, 5000, 50_000])
            yield (
                kind,
                '{"schema_version": 2, "note": ' + "[" * depth + "]" * depth + "}",
            )
            continue
        elif kind == "version":
            obj["schema_version"] = rng.choice([0, 3, -1, "2", 2.5, None, 99])
        elif kind == "unknown":
            where = rng.choice([obj, obj["design"], obj["scenario"], obj["plant"]])
            where[rng.choice(["bogus", "u_maxx", "Alpha", "__class__"])] = 1
        yield kind, json.dumps(obj)


def test_a_thousand_malformed_projects(tmp_path, capsys):
    store = Store(tmp_path / "store")
    store.save("keep", store.import_bytes("keep", json.dumps(_valid()).encode()))
    before = (store.root / "keep.tsproj.json").read_bytes()
    session = Session(store=store)  # what the Project panel's Upload calls
    spec0 = session.spec
    f = tmp_path / "bad.json"
    seen = set()
    for kind, text in _mutants(1000):
        f.write_text(text)
        code = main(["design", str(f), "--out", str(tmp_path / "o.json")])
        err = capsys.readouterr().err
        assert code == 2, (kind, text[:200], err)
        assert err.count("\n") == 1 and err.startswith("tsstudio: error: ")
        assert "Traceback" not in err
        with pytest.raises(SpecError):  # the GUI's upload path refuses it too
            session.upload("keep.tsproj.json", text.encode())
        seen.add(kind)
    assert len(seen) == 8
    assert (store.root / "keep.tsproj.json").read_bytes() == before
    assert session.spec is spec0 and session.name is None  # nothing was loaded
    assert not (tmp_path / "o.json").exists()


def test_a_50_mb_file(tmp_path, capsys):
    f = tmp_path / "huge.json"
    f.write_text('{"schema_version": 2, "note": "' + "x" * (50 * 1024 * 1024) + '"}')
    assert main(["design", str(f)]) == 2
    err = capsys.readouterr().err
    assert "limited to" in err and err.count("\n") == 1
    with pytest.raises(SpecError, match="limit"):
        Store(tmp_path / "s").import_bytes("huge", f.read_bytes())


@pytest.mark.parametrize(
    ("unit", "message"),
    [
        ("-", "design.u_max[0] = -3: must be in (0, inf)"),  # dimensionless
        ("", "design.u_max[0] = -3: must be in (0, inf)"),
        ("V", "design.u_max[0] = -3 V: must be in (0, inf) V"),
    ],
)
def test_a_dimensionless_unit_is_not_printed(unit, message) -> None:
    from tsstudio.storage.validate import _number

    with pytest.raises(SpecError) as err:
        _number(-3, "design.u_max[0]", 0.0, float("inf"), True, unit)
    assert str(err.value) == message
