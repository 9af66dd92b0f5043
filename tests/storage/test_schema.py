"""Project schema: round trips of every object, migration from version 1."""

from pathlib import Path

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tsstudio.errors import SpecError
from tsstudio.storage.schema import (
    SCHEMA_VERSION,
    AuxGains,
    DesignRecord,
    DesignSettings,
    GuiLayout,
    Layers,
    LevelRecord,
    LqrWeights,
    PlantRef,
    Project,
    ScenarioSettings,
    SolverRecord,
    StoredDesign,
    StoredTrace,
    VerificationRecord,
    decode_project,
    encode_project,
)
from tsstudio.storage.validate import load_project

FIXTURE = Path(__file__).parent.parent / "fixtures" / "project-v1.json"

num = st.floats(allow_nan=False, allow_infinity=False, width=64)
name = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12)
vec = st.lists(num, max_size=4)
mat = st.lists(vec, max_size=3)
opt = lambda s: st.none() | s  # noqa: E731

plants = st.builds(
    PlantRef,
    type=name,
    A=opt(st.lists(mat, max_size=2)),
    B=opt(st.lists(mat, max_size=2)),
    state_names=opt(st.lists(name)),
    input_names=opt(st.lists(name)),
)
lqrs = st.builds(LqrWeights, Q=opt(mat), R=opt(mat))
bounds = st.dictionaries(name, num | st.lists(num, min_size=2, max_size=2), max_size=3)
designs = st.builds(
    DesignSettings,
    uod=opt(bounds),
    u_max=opt(vec | num),
    udot_max=opt(vec),
    tau=opt(vec),
    x_max=opt(st.dictionaries(name, num, max_size=3)),
    alpha=opt(num),
    gains=opt(name | st.lists(mat, max_size=2)),
    lqr=opt(lqrs),
    saturation=opt(name),
    pairs=opt(name),
    uod_in_lmi=opt(st.booleans()),
    controller_uod=opt(bounds),
    uod_search=opt(st.dictionaries(name, st.lists(num, min_size=2, max_size=2))),
    enlarge=opt(st.booleans()),
    level_step=opt(num),
    samples=opt(st.integers()),
    mc_runs=opt(st.integers()),
    mc_t_end=opt(num),
    seed=opt(st.integers(0, 2**32)),
    backend=opt(name),
)
scenarios = st.builds(
    ScenarioSettings,
    x0=opt(st.dictionaries(name, num) | vec),
    x_d=opt(st.dictionaries(name, num) | vec),
    governor=opt(name),
    t_end=opt(num),
    sample_time=opt(num),
    iterations=opt(st.integers(0, 10**6)),
)
records = st.builds(
    DesignRecord,
    schema_version=st.just(1),
    plant=name,
    state_names=st.lists(name, max_size=3),
    P=mat,
    eta=num,
    eta0=num,
    det_Q=num,
    uod=bounds,
    controller_uod=bounds,
    alpha=num,
    gains=st.lists(mat, max_size=2),
    aux_gains=st.builds(AuxGains, H=opt(st.lists(mat, max_size=2))),
    level=st.builds(
        LevelRecord,
        eta0=num,
        eta=num,
        samples=st.integers(0, 10**6),
        step=num,
        stop=name,
        uod_trace=st.lists(vec, max_size=2),
    ),
    lmi_families=st.dictionaries(name, st.integers(0, 999), max_size=3),
    solver=st.builds(
        SolverRecord,
        name=name,
        status=name,
        native_status=name,
        build_s=num,
        solve_s=num,
        iterations=st.integers(0, 999),
        rescaled=st.booleans(),
        lmi_count=st.integers(0, 9999),
    ),
    notes=st.lists(name, max_size=2),
    verification=opt(
        st.builds(
            VerificationRecord,
            ok=st.booleans(),
            certificate_ok=st.booleans(),
            min_margin=opt(num),
            binding=name,
            lmi_checked=st.integers(0, 999),
            vdot_ok=st.booleans(),
            vdot_samples=st.integers(0, 10**6),
            vdot_max_ratio=opt(num),
            mc_runs=st.integers(0, 10**6),
            mc_violations=st.integers(0, 10**6),
            verdict=opt(st.sampled_from(["certified", "sample-backed", "refuted"])),
            reasons=st.lists(name, max_size=2),
            certified_level=opt(num),
            counterexample=opt(vec),
        )
    ),
)
stored = st.builds(
    StoredDesign,
    name=name,
    note=name,
    created=name,
    design=records,
)
traces = st.builds(
    StoredTrace,
    name=name,
    t=vec,
    x=mat,
    state_names=st.lists(name),
    u=opt(mat),
    x_t=opt(mat),
    c=opt(vec),
)
layouts = st.builds(
    GuiLayout,
    axes=opt(st.lists(name, max_size=3)),
    layers=opt(
        st.builds(
            Layers,
            projection=opt(st.booleans()),
            section=opt(st.booleans()),
            uod=opt(st.booleans()),
            slabs=opt(st.booleans()),
            paths=opt(st.booleans()),
        )
    ),
    camera=opt(name),
)
projects = st.builds(
    Project,
    schema_version=st.just(SCHEMA_VERSION),
    name=name,
    title=name,
    note=name,
    preset=opt(name),
    plant=opt(plants | name),
    design=opt(designs),
    scenario=opt(scenarios),
    designs=st.lists(stored, max_size=2),
    traces=st.lists(traces, max_size=2),
    gui=opt(layouts),
)


@pytest.mark.parametrize(
    "strategy",
    [plants, lqrs, designs, scenarios, stored, traces, layouts],
    ids=["plant", "lqr", "design", "scenario", "stored", "trace", "gui"],
)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_every_schema_object_round_trips(strategy, data):
    obj = data.draw(strategy)
    raw = msgspec.json.encode(obj)
    assert msgspec.json.decode(raw, type=type(obj)) == obj


@settings(max_examples=80, deadline=None)
@given(projects)
def test_project_round_trips_through_the_file_format(p):
    assert decode_project(encode_project(p)) == p


def test_version_1_fixture_migrates_and_loads():
    p = decode_project(FIXTURE.read_bytes())
    assert p.schema_version == SCHEMA_VERSION
    assert p.design.u_max == [12.0] and p.designs == [] and p.gui is None
    spec, scenario = load_project(str(FIXTURE))
    assert spec.plant == "pendulum" and spec.u_max.tolist() == [12.0]
    assert spec.udot_max.tolist() == [800.0] and spec.alpha == 1.0
    assert scenario.governor == "optimal" and scenario.x_d[1] == 0.3


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ('{"schema_version": 2, "desing": {}}', r"unknown field `desing`"),
        (
            '{"schema_version": 2, "design": {"umax": 1}}',
            r"design: object contains unknown field `umax`",
        ),
        (
            '{"schema_version": 3}',
            r"schema_version = 3: this TS Studio reads versions 1 to 2",
        ),
        ('{"schema_version": "2"}', r"schema_version = '2'"),
        (
            '{"schema_version": 2, "designs": [{"name": 1, "design": {}}]}',
            r"designs\[0\]\.name: expected `str`",
        ),
        ("[" * 70 + "]" * 70, r"must be a JSON object|nested"),
        # issue 9: a stored design is a typed record, not any object ...
        (
            '{"schema_version": 2, "designs": [{"name": "a", "design": {}}]}',
            r"designs\[0\]\.design: object missing required field `schema_version`",
        ),
        # ... and the GUI layout's layers are a closed set of names
        (
            '{"schema_version": 2, "gui": {"layers": {"__class__": true}}}',
            r"gui\.layers: object contains unknown field `__class__`",
        ),
        ('{"a": ' * 80 + "1" + "}" * 80, r"nested deeper than 64"),
    ],
)
def test_bad_files_name_the_field(text, pattern):
    with pytest.raises(SpecError, match=pattern):
        decode_project(text)
