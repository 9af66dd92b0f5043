"""Project JSON <-> DesignSpec, with field-by-field validation.

Every bad value raises SpecError naming the field (a JSON path such as
``design.u_max[0]``), the value, and what is allowed, with its unit.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.lmi.backends import DESIGN_BACKENDS
from tsstudio.plants.registry import get_plant, plant_names
from tsstudio.presets import get_preset, preset_names
from tsstudio.setpoint.gina import STRATEGIES
from tsstudio.setpoint.scenario import Scenario
from tsstudio.storage.schema import MAX_PROJECT_BYTES, DesignRecord, Project
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.nested import NestedDesign, NestedSpec

__all__ = [
    "design_record",
    "design_to_json",
    "load_project",
    "load_spec",
    "nested_to_json",
    "project_to_spec",
    "scenario_from_json",
    "scenario_to_json",
    "spec_from_json",
    "spec_to_json",
]

MAX_STATES = 64
SAMPLES = (100, 5_000_000)
"""Allowed boundary samples of the V' check (design.samples)."""
MC_RUNS = (0, 1_000_000)
"""Allowed Monte-Carlo runs (design.mc_runs)."""
MAX_VERTICES = 4096

_TOP = {
    "schema_version",
    "name",
    "title",
    "note",
    "preset",
    "plant",
    "design",
    "scenario",
    "designs",
    "traces",
    "gui",
}
_SCENARIO = {"x0", "x_d", "governor", "t_end", "sample_time", "iterations"}
_DESIGN = {
    "uod",
    "u_max",
    "udot_max",
    "tau",
    "x_max",
    "alpha",
    "gains",
    "lqr",
    "saturation",
    "pairs",
    "uod_in_lmi",
    "controller_uod",
    "uod_search",
    "enlarge",
    "level_step",
    "samples",
    "mc_runs",
    "mc_t_end",
    "seed",
    "backend",
}


def _fmt(v: Any) -> str:
    s = json.dumps(v) if not isinstance(v, float) else f"{v:g}"
    return s if len(s) <= 60 else s[:57] + "..."


def _number(
    v: Any,
    field: str,
    lo: float = -math.inf,
    hi: float = math.inf,
    open_lo: bool = False,
    unit: str = "",
) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise SpecError(f"{field} = {_fmt(v)}: must be a number")
    x = float(v)
    u = f" {unit}" if unit and unit != "-" else ""  # "-": dimensionless
    rng = f"{'(' if open_lo else '['}{lo:g}, {hi:g}{')' if math.isinf(hi) else ']'}"
    if not math.isfinite(x) or x > hi or x < lo or (open_lo and x <= lo):
        raise SpecError(f"{field} = {_fmt(v)}{u}: must be in {rng}{u}")
    return x


def _integer(v: Any, field: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise SpecError(f"{field} = {_fmt(v)}: must be a whole number in [{lo}, {hi}]")
    if not lo <= v <= hi:
        raise SpecError(f"{field} = {v}: must be in [{lo}, {hi}]")
    return v


def _vector(
    v: Any,
    field: str,
    length: int,
    units: tuple[str, ...],
    lo: float = 0.0,
    open_lo: bool = True,
) -> Array:
    if not isinstance(v, list):
        v = [v]
    if len(v) != length:
        raise SpecError(
            f"{field} has {len(v)} entries; the plant has {length} input(s)"
        )
    return np.array(
        [
            _number(x, f"{field}[{i}]", lo=lo, open_lo=open_lo, unit=units[i])
            for i, x in enumerate(v)
        ]
    )


def _matrix(
    v: Any, field: str, shape: tuple[int, ...] | None = None, ndim: int = 2
) -> Array:
    def depth(x: Any) -> int:
        return 1 + depth(x[0]) if isinstance(x, list) and x else 0

    if not isinstance(v, list) or depth(v) != ndim:
        raise SpecError(f"{field}: must be a {ndim}-level nested list of numbers")
    try:
        arr = np.array(v, dtype=object)
    except ValueError:
        arr = None
    if arr is None or arr.ndim != ndim:
        raise SpecError(f"{field}: rows of unequal length")
    if shape is not None and arr.shape != shape:
        raise SpecError(f"{field} has shape {list(arr.shape)}; expected {list(shape)}")
    out = np.empty(arr.shape)
    for idx, x in np.ndenumerate(arr):
        out[idx] = _number(x, f"{field}{list(idx)}")
    return out


def _dict(v: Any, field: str) -> dict:
    if not isinstance(v, dict):
        raise SpecError(f"{field}: must be an object")
    return v


def _choice(v: Any, field: str, choices: tuple[str, ...]) -> str:
    if v not in choices:
        raise SpecError(f"{field} = {_fmt(v)}: must be one of {', '.join(choices)}")
    return v


def _bool(v: Any, field: str) -> bool:
    if not isinstance(v, bool):
        raise SpecError(f"{field} = {_fmt(v)}: must be true or false")
    return v


def _unknown(obj: dict, allowed: set[str], where: str) -> None:
    extra = sorted(set(obj) - allowed)
    if extra:
        raise SpecError(
            f"{where}: unknown field(s) {', '.join(extra)}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )


def _plant(v: Any) -> tuple[str, dict[str, Any]]:
    if isinstance(v, str):
        v = {"type": v}
    p = _dict(v, "plant")
    kind = p.get("type")
    if kind == "ts-vertices":
        _unknown(p, {"type", "A", "B", "state_names", "input_names"}, "plant")
        if "A" not in p or "B" not in p:
            raise SpecError("plant: a ts-vertices plant needs A and B")
        A = _matrix(p["A"], "plant.A", ndim=3)
        r, n, n2 = A.shape
        if n != n2 or not 1 <= n <= MAX_STATES or not 1 <= r <= MAX_VERTICES:
            raise SpecError(
                f"plant.A has shape {list(A.shape)}; expected [r, n, n] with "
                f"1 <= n <= {MAX_STATES}, 1 <= r <= {MAX_VERTICES}"
            )
        B = _matrix(p["B"], "plant.B", ndim=3)
        if B.shape[:2] != (r, n) or not 1 <= B.shape[2] <= n:
            raise SpecError(
                f"plant.B has shape {list(B.shape)}; expected [{r}, {n}, m]"
            )
        names = p.get("state_names", [f"x{i + 1}" for i in range(n)])
        if (
            not isinstance(names, list)
            or len(names) != n
            or not all(isinstance(s, str) and s for s in names)
            or len(set(names)) != n
        ):
            raise SpecError(
                f"plant.state_names: must be {n} distinct non-empty strings"
            )
        return "ts-vertices", {"A": A, "B": B, "state_names": tuple(names)}
    _unknown(p, {"type"}, "plant")
    if kind not in plant_names():
        raise SpecError(
            f"plant.type = {_fmt(kind)}: must be one of ts-vertices, "
            f"{', '.join(plant_names())}"
        )
    return kind, {}


def _bounds_dict(
    v: Any,
    field: str,
    names: tuple[str, ...],
    units: dict[str, str],
    allow_interval: bool = False,
) -> dict:
    d = _dict(v, field)
    out: dict[str, Any] = {}
    for k, b in d.items():
        if k not in names:
            raise SpecError(f"{field}.{k}: unknown; choose from {', '.join(names)}")
        if allow_interval and isinstance(b, list):
            if len(b) != 2:
                raise SpecError(f"{field}.{k}: an interval is [lo, hi]")
            lo = _number(b[0], f"{field}.{k}[0]", unit=units.get(k, ""))
            hi = _number(b[1], f"{field}.{k}[1]", unit=units.get(k, ""))
            if not lo < hi:
                raise SpecError(f"{field}.{k} = {_fmt(b)}: need lo < hi")
            out[k] = (lo, hi)
        else:
            out[k] = _number(
                b, f"{field}.{k}", lo=0.0, open_lo=True, unit=units.get(k, "")
            )
    return out


def spec_from_json(obj: Any) -> DesignSpec | NestedSpec:
    """A DesignSpec from a project JSON object (see README, 'Project JSON').

    A project on a nested preset (``textbook/table-4.1``) gives its NestedSpec
    with the ``design`` fields applied to the outermost level (which the inner
    levels inherit limits, samples and checks from).
    """
    top = _dict(obj, "project")
    name = top.get("preset")
    if isinstance(name, str) and name in preset_names():
        pre = get_preset(name).spec
        if not isinstance(pre, DesignSpec):
            # a nested (``outer``) or switched (``base``) spec: the design fields
            # change its DesignSpec; a scene without a design takes none
            key = "outer" if isinstance(pre, NestedSpec) else "base"
            inner = getattr(pre, key, None)
            if not isinstance(inner, DesignSpec):
                extra = sorted(set(top) & {"design", "plant", "scenario"})
                if extra:
                    raise SpecError(
                        f"{extra[0]}: preset {name!r} is a scene without an LMI "
                        "design; it takes no design, plant or scenario"
                    )
                return pre
            spec = _design_spec_from_json(obj, inner)
            if spec.plant != inner.plant:
                return spec
            return dataclasses.replace(pre, **{key: spec})
    return _design_spec_from_json(obj)


def _design_spec_from_json(
    obj: Any, nested_base: DesignSpec | None = None
) -> DesignSpec:
    top = _dict(obj, "project")
    _unknown(top, _TOP, "project")
    if "schema_version" in top:
        _integer(top["schema_version"], "schema_version", 1, 2)
    if "preset" in top:
        name = top["preset"]
        if name not in preset_names():
            raise SpecError(
                f"preset = {_fmt(name)}: must be one of {', '.join(preset_names())}"
            )
        base = nested_base if nested_base is not None else get_preset(name).spec
    else:
        base = None
    if "plant" in top:
        kind, extra = _plant(top["plant"])
    elif base is not None:
        kind, extra = base.plant, {}
        if kind == "ts-vertices":
            extra = {
                "A": base.vertices_A,
                "B": base.vertices_B,
                "state_names": base.state_names,
            }
    else:
        raise SpecError("plant: missing (give a plant or a preset)")
    if base is not None and kind != base.plant:
        base = None  # a different plant: the preset's numbers do not apply

    if kind == "ts-vertices":
        n, m = extra["A"].shape[1], extra["B"].shape[2]
        state_names = extra["state_names"]
        state_units = {s: "" for s in state_names}
        input_units = ("",) * m
        premises: tuple[str, ...] = ()
        r = extra["A"].shape[0]
    else:
        plant = get_plant(kind)
        n, m = plant.n, plant.m
        state_names = plant.state_names
        state_units = dict(zip(plant.state_names, plant.state_units, strict=True))
        input_units = plant.input_units
        premises = plant.premise_names
        r = 2 ** len(plant.nonlinearities)
    punits = {z: state_units.get(z, "") for z in premises}

    d = _dict(top.get("design", {}), "design")
    _unknown(d, _DESIGN, "design")
    kw: dict[str, Any] = {}
    if base is not None:
        kw = {f: getattr(base, f) for f in DesignSpec.__dataclass_fields__}
    kw["plant"] = kind
    if kind == "ts-vertices":
        kw.update(vertices_A=extra["A"], vertices_B=extra["B"], state_names=state_names)
    for k in ("name", "title", "note"):
        if k in top:
            if not isinstance(top[k], str) or len(top[k]) > 10_000:
                raise SpecError(f"{k}: must be a string of at most 10000 characters")
            if k != "name":
                kw[k] = top[k]

    if "uod" in d:
        kw["uod"] = _bounds_dict(d["uod"], "design.uod", premises, punits, True)
    elif "uod" not in kw:
        kw["uod"] = {}
    missing = [z for z in premises if z not in kw["uod"]]
    if missing:
        raise SpecError(
            f"design.uod: missing bound for premise(s) {', '.join(missing)}"
        )
    if "u_max" in d:
        kw["u_max"] = _vector(d["u_max"], "design.u_max", m, input_units)
    elif "u_max" not in kw:
        raise SpecError("design.u_max: missing (input amplitude limit, > 0)")
    rate_units = tuple(f"{u}/s" if u else "1/s" for u in input_units)
    if "udot_max" in d:
        kw["udot_max"] = (
            None
            if d["udot_max"] is None
            else _vector(d["udot_max"], "design.udot_max", m, rate_units)
        )
    if "tau" in d:
        kw["tau"] = _vector(d["tau"], "design.tau", m, ("1/s",) * m)
    if "x_max" in d:
        kw["x_max"] = _bounds_dict(d["x_max"], "design.x_max", state_names, state_units)
    if "alpha" in d:
        kw["alpha"] = _number(d["alpha"], "design.alpha", lo=0.0, hi=1e6, unit="1/s")
    if "gains" in d:
        g = d["gains"]
        if isinstance(g, str):
            kw["gains"] = _choice(g, "design.gains", ("co-design", "linear", "lqr"))
        else:
            ndim = (
                3
                if isinstance(g, list)
                and g
                and isinstance(g[0], list)
                and g[0]
                and isinstance(g[0][0], list)
                else 2
            )
            F = _matrix(g, "design.gains", ndim=ndim)
            if F.ndim == 2:
                F = F[None]
            widths = (n, n + m) if kw.get("udot_max") is not None else (n,)
            if F.shape[0] not in (1, r) or F.shape[1] != m or F.shape[2] not in widths:
                raise SpecError(
                    f"design.gains has shape {list(F.shape)}; expected [{r}, {m}, "
                    f"{' or '.join(map(str, widths))}] (one F_j per vertex, u = F x)"
                )
            kw["gains"] = F
    if "lqr" in d:
        lq = _dict(d["lqr"], "design.lqr")
        _unknown(lq, {"Q", "R"}, "design.lqr")
        if "Q" in lq:
            kw["lqr_Q"] = _matrix(lq["Q"], "design.lqr.Q", (n, n))
        if "R" in lq:
            kw["lqr_R"] = _matrix(lq["R"], "design.lqr.R", (m, m))
    if "saturation" in d:
        kw["saturation"] = _choice(
            d["saturation"], "design.saturation", ("over", "avoid")
        )
    if "pairs" in d:
        kw["pairs"] = _choice(d["pairs"], "design.pairs", ("auto", "diagonal", "all"))
    if "uod_in_lmi" in d:
        kw["uod_in_lmi"] = _bool(d["uod_in_lmi"], "design.uod_in_lmi")
    if "controller_uod" in d:
        kw["controller_uod"] = (
            None
            if d["controller_uod"] is None
            else _bounds_dict(
                d["controller_uod"], "design.controller_uod", premises, punits, True
            )
        )
    if "uod_search" in d:
        us = _dict(d["uod_search"], "design.uod_search")
        out = {}
        for k, v in us.items():
            iv = _bounds_dict({k: v}, "design.uod_search", premises, punits, True)[k]
            if not isinstance(iv, tuple) or iv[0] <= 0:
                raise SpecError(
                    f"design.uod_search.{k}: must be [lo, hi] with 0 < lo < hi"
                )
            out[k] = iv
        kw["uod_search"] = out
    if "enlarge" in d:
        kw["enlarge"] = _bool(d["enlarge"], "design.enlarge")
    if "level_step" in d:
        kw["level_step"] = _number(
            d["level_step"], "design.level_step", 0.0, 10.0, True
        )
    if "samples" in d:
        kw["samples"] = _integer(d["samples"], "design.samples", *SAMPLES)
    if "mc_runs" in d:
        kw["mc_runs"] = _integer(d["mc_runs"], "design.mc_runs", *MC_RUNS)
    if "mc_t_end" in d:
        kw["mc_t_end"] = _number(d["mc_t_end"], "design.mc_t_end", 0.0, 1e4, True, "s")
    if "seed" in d:
        kw["seed"] = _integer(d["seed"], "design.seed", 0, 2**32 - 1)
    if "backend" in d:
        kw["backend"] = _choice(d["backend"], "design.backend", DESIGN_BACKENDS)
    if kw.get("udot_max") is None and kw.get("tau") is not None and "tau" in d:
        raise SpecError(
            "design.tau: only used with design.udot_max (the actuator model)"
        )
    if (
        isinstance(kw.get("gains"), str)
        and kw["gains"] == "lqr"
        and kind == "ts-vertices"
        and kw.get("lqr_Q") is None
    ):
        kw["lqr_Q"] = np.eye(n)
    return DesignSpec(**kw)


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, tuple | list):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def spec_to_json(spec: DesignSpec) -> dict[str, Any]:
    """The project JSON that reproduces ``spec`` (inverse of spec_from_json)."""
    if spec.plant == "ts-vertices":
        plant: Any = {
            "type": "ts-vertices",
            "A": _jsonable(spec.vertices_A),
            "B": _jsonable(spec.vertices_B),
            "state_names": list(spec.state_names),
        }
    else:
        plant = {"type": spec.plant}

    def bounds(d: dict | None) -> Any:
        if d is None:
            return None
        return {
            k: (list(v) if isinstance(v, tuple) else float(v)) for k, v in d.items()
        }

    design: dict[str, Any] = {
        "uod": bounds(spec.uod),
        "u_max": _jsonable(spec.u_max),
        "udot_max": _jsonable(spec.udot_max),
        "x_max": bounds(spec.x_max),
        "alpha": spec.alpha,
        "gains": spec.gains if isinstance(spec.gains, str) else _jsonable(spec.gains),
        "saturation": spec.saturation,
        "pairs": spec.pairs,
        "uod_in_lmi": spec.uod_in_lmi,
        "uod_search": {k: list(v) for k, v in spec.uod_search.items()},
        "enlarge": spec.enlarge,
        "level_step": spec.level_step,
        "samples": spec.samples,
        "mc_runs": spec.mc_runs,
        "mc_t_end": spec.mc_t_end,
        "seed": spec.seed,
        "backend": spec.backend,
    }
    if spec.tau is not None:
        design["tau"] = _jsonable(spec.tau)
    if spec.controller_uod is not None:
        design["controller_uod"] = bounds(spec.controller_uod)
    lqr = {}
    if spec.lqr_Q is not None:
        lqr["Q"] = _jsonable(spec.lqr_Q)
    if spec.lqr_R is not None:
        lqr["R"] = _jsonable(spec.lqr_R)
    if lqr:
        design["lqr"] = lqr
    out: dict[str, Any] = {"schema_version": 1, "plant": plant, "design": design}
    if spec.title:
        out["title"] = spec.title
    if spec.note:
        out["note"] = spec.note
    return out


def load_spec(arg: str) -> DesignSpec:
    """SPEC of the CLI: a preset name or a project JSON file (scenario checked too)."""
    return load_project(arg)[0]


def _spec_of(arg: str, obj: Any) -> DesignSpec:
    try:
        return spec_from_json(obj)
    except RecursionError:
        raise SpecError(f"SPEC {arg!r}: JSON nested too deeply") from None


def _read_json(arg: str) -> Any:
    """A project file: decoded strictly (storage.schema), migrated, as plain JSON."""
    import msgspec

    from tsstudio.storage.schema import decode_project

    path = Path(arg)
    if not path.is_file():
        raise SpecError(
            f"SPEC {arg!r}: not a preset ({', '.join(preset_names())}) "
            "nor a readable file"
        )
    size = path.stat().st_size
    if size > MAX_PROJECT_BYTES:
        raise SpecError(
            f"SPEC {arg!r}: {size} bytes; project files are limited to "
            f"{MAX_PROJECT_BYTES} bytes"
        )
    try:
        data = path.read_bytes()
    except OSError as err:
        raise SpecError(f"SPEC {arg!r}: cannot read: {err.strerror}") from None
    project = decode_project(data, where=f"SPEC {arg!r}")
    return msgspec.to_builtins(project)


def _finite_or_none(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def nested_to_json(nd: NestedDesign) -> dict[str, Any]:
    """The Design JSON of a nested design (Alg. 4.2.1).

    The outermost level's Design JSON, plus ``levels`` (one Design JSON per
    level without ``project``, innermost q = 1 first, each with ``q``, its
    ``nesting_margin`` to the enclosing level and its own ``verification``) and
    ``nested`` (zeta, the nested verdict, the nesting margins, the reasons).
    """
    out = design_to_json(nd.outer)
    levels = []
    for q, d in enumerate(nd.levels, start=1):
        rec = design_to_json(d)
        for k in ("project", "schema_version", "plant", "state_names"):
            rec.pop(k, None)
        rec["q"] = q
        margins = nd.nesting_margins
        rec["nesting_margin"] = (
            _finite_or_none(margins[q - 1]) if q <= len(margins) else None
        )
        levels.append(rec)
    out["levels"] = levels
    out["nested"] = {
        "zeta": len(nd.levels),
        "verdict": nd.verdict,
        "nesting_margins": [_finite_or_none(m) for m in nd.nesting_margins],
        "reasons": list(nd.reasons),
        "title": nd.spec.title,
    }
    return out


def design_to_json(design: Any) -> dict[str, Any]:
    """The Design JSON written by ``tsstudio design`` (README, 'Design JSON').

    A NestedDesign gives ``nested_to_json``.
    """
    if isinstance(design, NestedDesign):
        return nested_to_json(design)
    ver = design.verification

    def bound(v: tuple[float, float]) -> Any:
        return float(v[1]) if np.isclose(-v[0], v[1]) else [float(v[0]), float(v[1])]

    out: dict[str, Any] = {
        "schema_version": 1,
        "plant": design.spec.plant,
        "state_names": list(design.state_names),
        "P": design.P.tolist(),
        "eta": float(design.eta),
        "eta0": float(design.level.eta0),
        "det_Q": design.det_Q,
        "uod": {k: bound(v) for k, v in design.uod.items()},
        "controller_uod": {k: bound(v) for k, v in design.controller_uod.items()},
        "alpha": design.alpha,
        "gains": design.gains.tolist(),
        "aux_gains": {
            "H": None if design.H is None else design.H.tolist(),
            "J": None if design.J is None else design.J.tolist(),
        },
        "level": {
            "eta0": design.level.eta0,
            "eta": design.level.eta,
            "samples": design.level.samples,
            "step": design.level.step,
            "stop": design.level.stop,
            "uod_trace": [list(t) for t in design.level.uod_trace],
        },
        "lmi_families": dict(design.families),
        "solver": {
            "name": design.solver.name,
            "status": design.solver.status,
            "native_status": design.solver.native_status,
            "build_s": design.solver.build_s,
            "solve_s": design.solver.solve_s,
            "iterations": design.solver.iterations,
            "rescaled": design.solver.rescaled,
            "lmi_count": design.solver.lmi_count,
        },
        "notes": list(design.notes),
        "project": spec_to_json(design.spec),
    }
    if ver is not None:
        out["verification"] = {
            "ok": ver.ok,
            "certificate_ok": ver.certificate_ok,
            "min_margin": _finite_or_none(ver.min_margin),
            "binding": ver.binding,
            "lmi_checked": ver.lmi_checked,
            "vdot_ok": ver.vdot_ok,
            "vdot_samples": ver.vdot_samples,
            "vdot_max_ratio": _finite_or_none(ver.vdot_max_ratio),
            "mc_runs": ver.mc_runs,
            "mc_violations": ver.mc_violations,
            "mc_details": dict(ver.mc_details),
            "mc_t_end": ver.mc_t_end,
            "verdict": ver.verdict,
            "reasons": list(ver.reasons),
            "certified_level": _finite_or_none(ver.certified_level),
            "counterexample": None
            if ver.counterexample is None
            else list(ver.counterexample),
            "lmi_ok": ver.lmi_ok,
            "bounds_proven": ver.bounds_proven,
        }
    return out


def design_record(design: Any) -> DesignRecord:
    """The typed record of a Design that a project keeps (``design_to_json``, typed)."""
    return msgspec.convert(design_to_json(design), DesignRecord)


STATE_MAX = 1e6
"""|x0_i|, |x_d_i| bound of a scenario (SI units): far beyond every plant's
range here, and well below where a run's arithmetic overflows (1e300 gave an
infinite summary)."""


def scenario_from_json(obj: Any, spec: DesignSpec) -> Scenario | None:
    """The project's ``scenario`` (or its preset's), validated against the plant.

    x0 and x_d are objects state name -> value (missing states are 0) or full
    lists in the loop's state order (with the actuator state u last).
    """
    from tsstudio.synthesis.solve import build_model

    top = _dict(obj, "project")
    base = None
    if "preset" in top and top["preset"] in preset_names():
        base = get_preset(top["preset"]).scenario
    if "scenario" not in top:
        return base
    sc = _dict(top["scenario"], "scenario")
    _unknown(sc, _SCENARIO, "scenario")
    names = build_model(spec).state_names
    n = len(names)

    def vec(key: str) -> Array:
        if key not in sc:
            if base is not None:
                return getattr(base, key)
            raise SpecError(f"scenario.{key}: missing ({', '.join(names)})")
        v = sc[key]
        if isinstance(v, dict):
            out = np.zeros(n)
            for k, x in v.items():
                if k not in names:
                    raise SpecError(
                        f"scenario.{key}.{k}: unknown; choose from {', '.join(names)}"
                    )
                out[names.index(k)] = _number(
                    x, f"scenario.{key}.{k}", -STATE_MAX, STATE_MAX
                )
            return out
        if not isinstance(v, list) or len(v) != n:
            raise SpecError(
                f"scenario.{key}: need {n} values ({', '.join(names)}) "
                "or an object state -> value"
            )
        return np.array(
            [
                _number(x, f"scenario.{key}[{i}]", -STATE_MAX, STATE_MAX)
                for i, x in enumerate(v)
            ]
        )

    kw: dict[str, Any] = {"x0": vec("x0"), "x_d": vec("x_d")}
    if "governor" in sc:
        kw["governor"] = _choice(
            sc["governor"], "scenario.governor", (*STRATEGIES, "none")
        )
    if "t_end" in sc:
        kw["t_end"] = _number(sc["t_end"], "scenario.t_end", 0.0, 600.0, True, "s")
    if "sample_time" in sc:
        kw["sample_time"] = _number(
            sc["sample_time"], "scenario.sample_time", 0.0, 1.0, True, "s"
        )
    if "iterations" in sc:
        kw["iterations"] = _integer(sc["iterations"], "scenario.iterations", 1, 10_000)
    if base is not None:
        return base.replace(**kw)
    return Scenario(**kw)


def load_project(arg: str) -> tuple[DesignSpec, Scenario | None]:
    """SPEC of the CLI with its scenario: a preset name or a project JSON file."""
    if arg in preset_names():
        p = get_preset(arg)
        return p.spec, p.scenario
    obj = _read_json(arg)
    spec = _spec_of(arg, obj)
    return spec, scenario_from_json(obj, spec)


def scenario_to_json(scenario: Scenario | None, names: tuple[str, ...]) -> Any:
    """The ``scenario`` object of a project (state name -> value)."""
    if scenario is None:
        return None

    def named(v: Array) -> dict[str, float]:
        return {k: float(x) for k, x in zip(names, v, strict=True) if x != 0}

    return {
        "x0": named(scenario.x0),
        "x_d": named(scenario.x_d),
        "governor": scenario.governor,
        "t_end": scenario.t_end,
        "sample_time": scenario.sample_time,
        "iterations": scenario.iterations,
    }


def project_to_spec(project: Project) -> tuple[Any, Any]:
    """(DesignSpec, Scenario or None) of a project, validated field by field."""
    obj = msgspec.to_builtins(project)
    spec = spec_from_json(obj)
    return spec, scenario_from_json(obj, spec)
