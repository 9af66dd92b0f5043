"""Versioned project files: msgspec Structs, migrations, strict decoding.

A project is data (never evaluated): decoded with unknown fields refused by
name, size-limited, migrated from every earlier schema version, and then
validated field by field (studio.spec) before any engine sees it.

Version history
---------------
1  the CLI project of issue 2: plant, design, scenario, preset, title, note.
2  adds stored designs (name, note, Design JSON), stored traces and the GUI
   layout; ``schema_version`` is required on save. Issue 11 (still version 2,
   optional fields only): a stored nested design (Alg. 4.2.1) carries
   ``levels`` (one record per nested level, innermost first) and ``nested``.
"""

from __future__ import annotations

import json
import re
from typing import Any

import msgspec

from tsstudio.errors import SpecError

__all__ = [
    "MAX_PROJECT_BYTES",
    "SCHEMA_VERSION",
    "DesignSettings",
    "AuxGains",
    "DesignRecord",
    "GuiLayout",
    "LevelRecord",
    "NestedLevelRecord",
    "NestedRecord",
    "SolverRecord",
    "VerificationRecord",
    "Layers",
    "LqrWeights",
    "PlantRef",
    "Project",
    "ScenarioSettings",
    "StoredDesign",
    "StoredTrace",
    "decode_project",
    "encode_project",
    "migrate",
]

SCHEMA_VERSION = 2
MAX_PROJECT_BYTES = 10 * 1024 * 1024
_MAX_DEPTH = 64

Matrix = list[list[float]]
Bound = float | list[float]


class _Base(msgspec.Struct, forbid_unknown_fields=True, omit_defaults=True):
    pass


class PlantRef(_Base):
    """A registered plant by name, or a T-S model by its vertices."""

    type: str
    A: list[Matrix] | None = None
    B: list[Matrix] | None = None
    state_names: list[str] | None = None
    input_names: list[str] | None = None


class LqrWeights(_Base):
    Q: Matrix | None = None
    R: Matrix | None = None


class DesignSettings(_Base):
    """The design fields of the project JSON (README, 'Project JSON')."""

    uod: dict[str, Bound] | None = None
    u_max: list[float] | float | None = None
    udot_max: list[float] | float | None = None
    tau: list[float] | float | None = None
    x_max: dict[str, float] | None = None
    alpha: float | None = None
    gains: str | list[Any] | None = None
    lqr: LqrWeights | None = None
    saturation: str | None = None
    pairs: str | None = None
    uod_in_lmi: bool | None = None
    controller_uod: dict[str, Bound] | None = None
    uod_search: dict[str, list[float]] | None = None
    enlarge: bool | None = None
    level_step: float | None = None
    samples: int | None = None
    mc_runs: int | None = None
    mc_t_end: float | None = None
    seed: int | None = None
    backend: str | None = None


class ScenarioSettings(_Base):
    x0: dict[str, float] | list[float] | None = None
    x_d: dict[str, float] | list[float] | None = None
    governor: str | None = None
    t_end: float | None = None
    sample_time: float | None = None
    iterations: int | None = None


class SolverRecord(_Base):
    name: str
    status: str
    native_status: str
    build_s: float
    solve_s: float
    iterations: int
    rescaled: bool
    lmi_count: int


class LevelRecord(_Base):
    """Algorithm 3.2.1 bookkeeping of a Design."""

    eta0: float
    eta: float
    samples: int
    step: float
    stop: str
    uod_trace: list[list[float]] = []


class AuxGains(_Base):
    H: list[Matrix] | None = None
    J: list[Matrix] | None = None


class VerificationRecord(_Base):
    """The verdict of a Design and its evidence (non-finite numbers as null).

    Files written before the graded verdict have no ``verdict``: it reads None.
    """

    ok: bool
    certificate_ok: bool
    min_margin: float | None
    binding: str
    lmi_checked: int
    vdot_ok: bool
    vdot_samples: int
    vdot_max_ratio: float | None
    mc_runs: int
    mc_violations: int
    mc_details: dict[str, int] = {}
    mc_t_end: float = 0.0
    verdict: str | None = None
    reasons: list[str] = []
    certified_level: float | None = None
    counterexample: list[float] | None = None
    lmi_ok: bool | None = None
    bounds_proven: bool | None = None


class NestedLevelRecord(_Base):
    """One level of a nested design (Alg. 4.2.1): a Design JSON without project.

    ``q`` = 1 is the innermost level; ``nesting_margin`` = min eig(P_q/eta_q -
    P_q+1/eta_q+1) (None for the outermost level).
    """

    q: int
    P: Matrix
    eta: float
    eta0: float
    det_Q: float
    uod: dict[str, Bound]
    controller_uod: dict[str, Bound]
    alpha: float
    gains: list[Matrix]
    aux_gains: AuxGains
    level: LevelRecord
    lmi_families: dict[str, int]
    solver: SolverRecord
    notes: list[str] = []
    nesting_margin: float | None = None
    verification: VerificationRecord | None = None


class NestedRecord(_Base):
    """The nested set's summary: zeta levels, its verdict and nesting margins."""

    zeta: int
    verdict: str
    nesting_margins: list[float | None]
    reasons: list[str] = []
    title: str = ""


class DesignRecord(_Base):
    """The Design JSON (README, 'Design JSON'), typed: what a project keeps."""

    schema_version: int
    plant: str
    state_names: list[str]
    P: Matrix
    eta: float
    eta0: float
    det_Q: float
    uod: dict[str, Bound]
    controller_uod: dict[str, Bound]
    alpha: float
    gains: list[Matrix]
    aux_gains: AuxGains
    level: LevelRecord
    lmi_families: dict[str, int]
    solver: SolverRecord
    notes: list[str] = []
    project: Project | None = None
    verification: VerificationRecord | None = None
    levels: list[NestedLevelRecord] | None = None
    """A nested design's levels, innermost (q = 1) first; the record's own
    fields are the outermost level's."""
    nested: NestedRecord | None = None


class StoredDesign(_Base):
    """A Design kept in the project: its record, a name and a note."""

    name: str
    design: DesignRecord
    note: str = ""
    created: str = ""


class StoredTrace(_Base):
    name: str
    t: list[float]
    x: list[list[float]]
    state_names: list[str]
    u: list[list[float]] | None = None
    x_t: list[list[float]] | None = None
    c: list[float] | None = None


class Layers(_Base):
    """The DA view's layers: a closed set of names (no other key is accepted)."""

    projection: bool | None = None
    section: bool | None = None
    uod: bool | None = None
    slabs: bool | None = None
    paths: bool | None = None


class GuiLayout(_Base):
    axes: list[str] | None = None
    layers: Layers | None = None
    camera: str | None = None


class Project(_Base):
    """A TS Studio project, schema version 2."""

    schema_version: int
    name: str = ""
    title: str = ""
    note: str = ""
    preset: str | None = None
    plant: PlantRef | str | None = None
    design: DesignSettings | None = None
    scenario: ScenarioSettings | None = None
    designs: list[StoredDesign] = []
    traces: list[StoredTrace] = []
    gui: GuiLayout | None = None


def _reject_constant(name: str) -> float:
    raise SpecError(f"JSON constant {name} is not allowed: numbers must be finite")


def _depth(obj: Any, limit: int) -> int:
    stack = [(obj, 1)]
    deepest = 0
    while stack:
        o, d = stack.pop()
        deepest = max(deepest, d)
        if d > limit:
            return d
        if isinstance(o, dict):
            stack.extend((v, d + 1) for v in o.values())
        elif isinstance(o, list):
            stack.extend((v, d + 1) for v in o)
    return deepest


def migrate(obj: dict[str, Any]) -> dict[str, Any]:
    """Bring a decoded project object to SCHEMA_VERSION (pure: returns a copy)."""
    v = obj.get("schema_version", 1)
    if isinstance(v, bool) or not isinstance(v, int):
        raise SpecError(f"schema_version = {v!r}: must be a whole number")
    if v < 1 or v > SCHEMA_VERSION:
        raise SpecError(
            f"schema_version = {v}: this TS Studio reads versions 1 to {SCHEMA_VERSION}"
        )
    out = dict(obj)
    if v == 1:
        # v1 -> v2: same fields; the stored designs, traces and layout start empty
        out["schema_version"] = 2
    return out


def decode_project(data: bytes | str, where: str = "project") -> Project:
    """Decode, migrate and type-check a project file. SpecError names the field."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    if len(data) > MAX_PROJECT_BYTES:
        raise SpecError(
            f"{where}: {len(data)} bytes; project files are limited to "
            f"{MAX_PROJECT_BYTES} bytes"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SpecError(f"{where}: not UTF-8 text (byte {err.start})") from None
    try:
        obj = json.loads(text, parse_constant=_reject_constant)
    except SpecError as err:  # NaN / Infinity: say where it stands
        m = re.search(r"-?Infinity|NaN", text)
        at = ""
        if m is not None:
            line = text.count("\n", 0, m.start()) + 1
            col = m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1
            at = f" line {line} column {col}:"
        raise SpecError(f"{where}:{at} {err}") from None
    except json.JSONDecodeError as err:
        raise SpecError(
            f"{where}: invalid JSON at line {err.lineno} column {err.colno}: {err.msg}"
        ) from None
    except RecursionError:
        raise SpecError(f"{where}: JSON nested too deeply") from None
    if not isinstance(obj, dict):
        raise SpecError(f"{where}: must be a JSON object")
    if _depth(obj, _MAX_DEPTH) > _MAX_DEPTH:
        raise SpecError(f"{where}: JSON nested deeper than {_MAX_DEPTH} levels")
    obj = migrate(obj)
    try:
        return msgspec.convert(obj, Project)
    except msgspec.ValidationError as err:
        raise SpecError(_message(str(err), where)) from None


def _message(text: str, where: str) -> str:
    """msgspec's "Expected `float`, got `str` - at `$.design.u_max[0]`" as
    "<where>: design.u_max[0]: expected `float`, got `str`"."""
    msg, _, loc = text.partition(" - at `")
    loc = loc.rstrip("`").removeprefix("$").removeprefix(".")
    msg = msg[:1].lower() + msg[1:]
    return f"{where}: {loc}: {msg}" if loc else f"{where}: {msg}"


def encode_project(project: Project) -> bytes:
    """Canonical JSON bytes of a project (sorted keys, indented)."""
    raw = msgspec.json.encode(project)
    return msgspec.json.format(raw, indent=1)
