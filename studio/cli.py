"""The ``tsstudio`` command line.

Exit codes: 0 success; 2 bad input (one line on stderr naming the field);
3 infeasible design (naming the LMI family); 4 a design was produced but its
verdict is below ``--require`` (certified > sample-backed > refuted; default
sample-backed), or the scenario left a limit or did not converge (``simulate``);
1 an internal error (one line).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from tsstudio.cluster import ClusterError
from tsstudio.errors import InfeasibleError, SpecError

__all__ = ["main"]

EXIT_OK, EXIT_INTERNAL, EXIT_SPEC, EXIT_INFEASIBLE, EXIT_UNVERIFIED = 0, 1, 2, 3, 4


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        print(f"tsstudio: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_SPEC)


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if v < 0 or v > 10_000_000:
        raise argparse.ArgumentTypeError(f"{v} must be in [0, 10000000]")
    return v


def _require(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--require",
        choices=("certified", "sample-backed"),
        default="sample-backed",
        help="the weakest verdict that exits 0 (default sample-backed)",
    )


def _meets(design: object, required: str) -> bool:
    ver = getattr(design, "verification", None)
    return ver is not None and ver.meets(required)


SCHEDULER_DEFAULT = "none"
"""design/simulate/export work in this process unless told (docs/decisions.md,
"dask": a LocalCluster costs ~2 s of start-up and gains nothing over the forked
workers on one machine); ``sweep`` starts a LocalCluster by default."""


def _scheduler(
    p: argparse.ArgumentParser, default: str, workers: str = "worker processes"
) -> None:
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS|local|none",
        default=default,
        help="where the batch work runs: a running dask scheduler's address "
        "(tcp://host:8786), 'local' (a LocalCluster of --workers processes, "
        f"started and closed), 'none' (this process) (default {default})",
    )
    p.add_argument(
        "--workers",
        type=_positive_int,
        default=2,
        help=f"{workers} of a local cluster (default 2)",
    )


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="tsstudio", description="TS Studio: T-S controller design")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)
    sub.add_parser("presets", help="list the preset names, one a line")
    d = sub.add_parser("design", help="synthesise and verify a design")
    d.add_argument("spec", metavar="SPEC", help="a preset name or a project JSON file")
    d.add_argument(
        "--out", default="design.json", help="Design JSON (default design.json)"
    )
    d.add_argument("--samples", type=_positive_int, help="boundary samples (>= 100)")
    d.add_argument("--mc", type=_positive_int, help="Monte-Carlo runs")
    d.add_argument(
        "--backend",
        # lmi.backends.DESIGN_BACKENDS and arrow.ARROW_BLOCKS, spelled out: importing
        # the engine here would cost every command a second (tested equal)
        choices=("auto", "clarabel", "cvxpy", "arrow"),
        help="LMI solver path (auto: direct Clarabel below 200 LMIs, the arrow "
        "interior-point method from 200 on)",
    )
    _require(d)
    _scheduler(d, SCHEDULER_DEFAULT)
    sm = sub.add_parser("simulate", help="design, then run the set-point scenario")
    sm.add_argument("spec", metavar="SPEC", help="a preset name or a project JSON file")
    sm.add_argument(
        "--governor",
        choices=("optimal", "single-level", "fuzzy", "curve", "none"),
        help="GINA strategy (default: SPEC's)",
    )
    sm.add_argument("--t-end", type=float, help="simulated time [s]")
    sm.add_argument(
        "--allocation",
        choices=("lisa", "static"),
        help="tracking presets: LISA's time-varying limits (default) or the "
        "static (2.50)/(2.51) share",
    )
    sm.add_argument(
        "--out", default="trace.json", help="trace JSON (default trace.json)"
    )
    sm.add_argument("--mc", type=_positive_int, help="Monte-Carlo runs of the design")
    _require(sm)
    _scheduler(sm, SCHEDULER_DEFAULT)
    ex = sub.add_parser("export", help="design (and scenario), then write a bundle")
    ex.add_argument("spec", metavar="SPEC", help="a preset name or a project JSON file")
    ex.add_argument("--out", required=True, help="bundle folder (new or empty)")
    ex.add_argument("--mc", type=_positive_int, help="Monte-Carlo runs of the design")
    _require(ex)
    _scheduler(ex, SCHEDULER_DEFAULT)
    sw = sub.add_parser(
        "sweep", help="one verified design per value of a parameter, as a table"
    )
    sw.add_argument("spec", metavar="SPEC", help="a preset name or a project JSON file")
    sw.add_argument(
        "--param",
        required=True,
        metavar="NAME=START:STOP:COUNT",
        help="the swept field: alpha, u_max, u_max[i], x_max.<state>, "
        "uod.<premise>, uod.<premise>.lo/.hi; COUNT values from START to STOP",
    )
    sw.add_argument(
        "--out",
        metavar="FILE",
        help="write the table as FILE.csv and FILE.json (a .csv/.json suffix "
        "of FILE is dropped first)",
    )
    sw.add_argument("--samples", type=_positive_int, help="boundary samples (>= 100)")
    sw.add_argument("--mc", type=_positive_int, help="Monte-Carlo runs per point")
    _scheduler(sw, "local")
    vb = sub.add_parser("verify-bundle", help="re-run a bundle and compare")
    vb.add_argument("dir", metavar="DIR", help="the bundle folder")
    sv = sub.add_parser("serve", help="start the studio (a viser web app)")
    sv.add_argument(
        "--host", default="127.0.0.1", help="bind address (default 127.0.0.1)"
    )
    sv.add_argument(
        "--port", type=_positive_int, default=8080, help="port (default 8080)"
    )
    sv.add_argument("--project", help="a project JSON file or preset to open")
    sv.add_argument(
        "--store", help="project store folder (default: the user's data dir)"
    )
    _scheduler(
        sv,
        "local",
        "worker processes in each lane (the proofs, the sampled checks)",
    )
    tr = sub.add_parser(
        "trajectory", help="plan a waypoint trajectory (Algorithm 8.2.1, Ch. 8)"
    )
    tr.add_argument("spec", metavar="SPEC", help="a trajectory preset name")
    tr.add_argument(
        "--optimise",
        action="store_true",
        help="optimise waypoint velocities and piece times within (12.13)",
    )
    tr.add_argument("--out", help="trajectory JSON to write")
    tr.add_argument(
        "--budget",
        type=float,
        default=None,
        help="the optimiser's search budget [s] (default 1; with --optimise only; "
        "the final re-timing of the best point comes on top)",
    )
    return p


def _summary(design: object) -> str:
    from tsstudio.synthesis.design import Design

    assert isinstance(design, Design)
    s = design.solver
    lines = [
        f"plant        {design.spec.plant}",
        f"states       {', '.join(design.state_names)}",
        f"uod          {design.uod_text()}",
        f"alpha        {design.alpha:g} 1/s",
        f"det Q        {design.det_Q:.6g}   (Q = eta P^-1, plant units)",
        f"eta          {design.eta:.4g}   (Alg. 3.2.1 part 2: {design.level.stop})",
        f"LMIs         {s.lmi_count}: "
        + ", ".join(f"{k} x{v}" for k, v in design.families.items()),
        f"solver       {s.name}: {s.status} ({s.native_status}), "
        f"build {s.build_s:.3f} s, "
        f"solve {s.solve_s:.3f} s, {s.iterations} iterations"
        + (", re-scaled" if s.rescaled else ""),
    ]
    if design.verification is not None:
        ver = design.verification
        lines.append(f"verdict      {ver.verdict.upper()}")
        lines += [f"  because    {r}" for r in ver.reasons]
        if ver.counterexample is not None:
            cx = np.round(np.asarray(ver.counterexample), 6).tolist()
            lines.append(f"  counterexample x = {cx}")
    lines += [f"note         {n}" for n in design.notes]
    return "\n".join(lines)


def _effort(args: argparse.Namespace) -> dict[str, int]:
    """--samples / --mc as DesignSpec fields, each range-checked."""
    from tsstudio.storage.validate import MC_RUNS, SAMPLES

    out: dict[str, int] = {}
    if getattr(args, "samples", None) is not None:
        if not SAMPLES[0] <= args.samples <= SAMPLES[1]:
            raise SpecError(
                f"--samples = {args.samples}: must be in [{SAMPLES[0]}, {SAMPLES[1]}]"
            )
        out["samples"] = args.samples
    if getattr(args, "mc", None) is not None:
        if not MC_RUNS[0] <= args.mc <= MC_RUNS[1]:
            lo, hi = MC_RUNS
            raise SpecError(f"--mc = {args.mc}: must be in [{lo}, {hi}]")
        out["mc_runs"] = args.mc
    return out


def _overrides(spec: object, args: argparse.Namespace) -> object:
    """SPEC with --samples / --mc / --backend applied (each range-checked)."""
    changes: dict[str, object] = dict(_effort(args))
    if getattr(args, "backend", None) is not None:
        changes["backend"] = args.backend
    if not changes:
        return spec
    if hasattr(spec, "replace"):  # a DesignSpec, or a NestedSpec (to its outer level)
        return spec.replace(**changes)  # type: ignore[attr-defined]
    base = getattr(spec, "base", None)
    if base is not None:  # a SwitchedSpec: its base DesignSpec
        import dataclasses

        return dataclasses.replace(spec, base=base.replace(**changes))  # type: ignore[arg-type]
    flag = next(iter(changes))
    raise SpecError(f"--{flag.split('_')[0]}: this preset has no LMI design")


@contextlib.contextmanager
def _cluster(args: argparse.Namespace) -> Iterator[object]:
    """--scheduler: the dask client the command's batch work goes to, or None."""
    choice = str(getattr(args, "scheduler", "none") or "none").strip()
    if choice.lower() == "none":
        yield None
        return
    from tsstudio import cluster

    if not 1 <= args.workers <= 64:
        raise SpecError(f"--workers = {args.workers}: must be in [1, 64]")
    address = None if choice.lower() == "local" else choice
    client = cluster.connect(address, n_workers=args.workers)
    try:
        with cluster.use(client):
            yield client
    finally:
        cluster.close(client)


def _nested_summary(nd: object) -> str:
    """The per-level table of a nested design (Table 4.1's columns) and its verdict."""
    from tsstudio.synthesis.nested import NestedDesign

    assert isinstance(nd, NestedDesign)
    lines = [
        f"nested       zeta = {len(nd.levels)} levels (Alg. 4.2.1), "
        f"{nd.spec.title or nd.spec.outer.plant}",
        f"{'q':>3} {'alpha':>6} {'uod':>22} {'eta':>7} {'det Q':>10} "
        f"{'nesting margin':>15}  verdict        stop",
    ]
    for q, d in enumerate(nd.levels, start=1):
        uod = d.uod_text()
        mg = nd.nesting_margins[q - 1] if q <= len(nd.nesting_margins) else None
        verdict = d.verification.verdict if d.verification is not None else "-"
        lines.append(
            f"{q:>3} {d.alpha:>6g} {uod:>22} {d.eta:>7.4g} {d.det_Q:>10.6g} "
            f"{'-' if mg is None else f'{mg:.3g}':>15}  {verdict:<14} {d.level.stop}"
        )
    lines.append(f"verdict      {nd.verdict.upper()} (the nested set)")
    lines += [f"  because    {r}" for r in nd.reasons]
    for q, d in enumerate(nd.levels, start=1):
        if d.verification is not None:
            lines += [f"  q = {q}: {r}" for r in d.verification.reasons]
    return "\n".join(lines)


def _cmd_design(args: argparse.Namespace) -> int:
    from tsstudio.storage.validate import design_to_json, load_spec
    from tsstudio.synthesis.nested import NestedSpec, synthesize_nested
    from tsstudio.synthesis.pipeline import synthesize

    spec = load_spec(args.spec)
    _not_trajectory(spec, args.spec, "design")
    if _is_ballbot(spec):
        return _design_ballbot(spec, args)
    spec = _overrides(spec, args)
    if _is_scene(spec):
        return _design_scene(spec, args)
    if _is_switched(spec):
        return _design_switched(spec, args)
    with _cluster(args):
        t0 = time.perf_counter()
        if isinstance(spec, NestedSpec):
            design = synthesize_nested(spec)
        else:
            design = synthesize(spec)
        elapsed = time.perf_counter() - t0
    out = _write_json(args.out, design_to_json(design))
    if isinstance(spec, NestedSpec):
        print(_nested_summary(design))
        ok = design.meets(args.require)  # type: ignore[attr-defined]
    else:
        print(_summary(design))
        ok = _meets(design, args.require)
    print(f"wrote        {out} ({elapsed:.2f} s)")
    return EXIT_OK if ok else EXIT_UNVERIFIED


def _is_switched(spec: object) -> bool:
    from tsstudio.synthesis.switched import SwitchedSpec

    return isinstance(spec, SwitchedSpec)


def _is_scene(spec: object) -> bool:
    from tsstudio.presets import AccScene

    return isinstance(spec, AccScene)


def _is_ballbot(spec: object) -> bool:
    from tsstudio.presets import BallbotScene

    return isinstance(spec, BallbotScene)


def _ballbot_design(scene: object, args: argparse.Namespace) -> object:
    """The scene's two units, with --samples / --mc range-checked."""
    from tsstudio.setpoint.ballbot import design_units

    kw = _effort(args)
    if getattr(args, "backend", None) not in (None, "auto", "clarabel"):
        raise SpecError(
            "--backend: the Ballbot units are solved on the direct path (their "
            "360-model problem by its rotation symmetry)"
        )
    return design_units(scene.variant, **kw)  # type: ignore[attr-defined]


def _ballbot_verdict(bd: object) -> str:
    from tsstudio.synthesis.design import VERDICTS

    units = (bd.pcu, bd.vcu)  # type: ignore[attr-defined]
    return min(
        (u.verification.verdict for u in units), key=VERDICTS.index
    )


def _design_ballbot(scene: object, args: argparse.Namespace) -> int:
    from tsstudio.storage.validate import design_to_json

    t0 = time.perf_counter()
    bd = _ballbot_design(scene, args)
    elapsed = time.perf_counter() - t0
    verdict = _ballbot_verdict(bd)
    units = {}
    for name in ("pcu", "vcu"):
        rec = design_to_json(getattr(bd, name))
        rec.pop("project", None)
        units[name] = rec
    out = _write_json(
        args.out,
        {
            "schema_version": 1,
            "kind": "ballbot",
            "plant": "ballbot",
            "variant": bd.variant,  # type: ignore[attr-defined]
            "u_max": bd.u_max,  # type: ignore[attr-defined]
            "verdict": verdict,
            "units": units,
            "seconds": dict(bd.seconds),  # type: ignore[attr-defined]
        },
    )
    print(f"scene        {scene.title}")  # type: ignore[attr-defined]
    for name in ("pcu", "vcu"):
        d = getattr(bd, name)
        s = d.solver
        red = (
            f", {s.lmi_count} of {s.reduced_from} LMIs solved" if s.reduced_from else ""
        )
        print(
            f"{name.upper():<13}{len(d.state_names)} states, det Q {d.det_Q:.4g}, "
            f"solve {s.solve_s:.3g} s{red}, {bd.seconds[name]:.2f} s with the "  # type: ignore[attr-defined]
            f"verification"
        )
        print(f"             {d.verification.summary()}")
    print(f"s_u_max      {bd.u_max:g} V per motor for the planar units")  # type: ignore[attr-defined]
    print(f"verdict      {verdict.upper()} (the worse unit)")
    print(f"wrote        {out} ({elapsed:.2f} s)")
    ok = verdict in ("certified", "sample-backed") and (
        args.require != "certified" or verdict == "certified"
    )
    return EXIT_OK if ok else EXIT_UNVERIFIED


def _simulate_ballbot(scene: object, args: argparse.Namespace) -> int:
    from tsstudio.plants.ballbot import STATE_NAMES
    from tsstudio.setpoint.ballbot import UNITS, run_ballbot

    if args.governor not in (None, "optimal", "none"):
        raise SpecError(
            f"--governor = {args.governor}: the Ballbot's units run GINA by Alg. "
            "6.3.1 ('optimal', the default) or not at all ('none')"
        )
    if args.t_end is not None and not 0 < args.t_end <= 600:
        raise SpecError(f"--t-end = {args.t_end:g} s: must be in (0, 600] s")
    _in_process(args, "a Ballbot run")
    bd = _ballbot_design(scene, args)
    gina = args.governor != "none"
    tr = run_ballbot(bd, scene.set_points, gina=gina, t_end=args.t_end)  # type: ignore[attr-defined,arg-type]

    def lst(a: object) -> object:
        return np.asarray(a).tolist()

    legs = [tr.leg_time(k) for k in range(1, len(tr.set_points))]
    settled = [tr.settling_time(k) for k in range(1, len(tr.set_points))]
    max_u = float(np.max(np.abs(tr.u)))
    max_demand = float(np.max(np.abs(tr.u_demand)))
    ratio = float(np.max(tr.V / tr.eta))
    reached = bool(np.all(np.isfinite(tr.reached[-1:])))
    summary = {
        "variant": tr.variant,
        "gina": gina,
        "legs": [None if not np.isfinite(x) else x for x in legs],
        "settling_2pct": [None if not np.isfinite(x) else x for x in settled],
        "max_abs_u": max_u,
        "max_abs_u_demand": max_demand,
        "max_V_over_eta": ratio,
        "in_da": bool(tr.in_da.all()),
        "fell": tr.fell,
        "last_reached": reached,
    }
    obj = {
        "t": lst(tr.t),
        "x": lst(tr.x),
        "u": lst(tr.u),
        "u_demand": lst(tr.u_demand),
        "x_t": lst(tr.x_t),
        "state_names": list(STATE_NAMES),
        "unit": [UNITS[int(k)] for k in tr.unit],
        "unit_names": list(UNITS),
        "target": lst(tr.target),
        "c": lst(tr.c),
        "V": lst(tr.V),
        "eta": lst(tr.eta),
        "set_points": [[p.x, p.y, p.gamma] for p in tr.set_points],
        "activated": [None if not np.isfinite(x) else x for x in tr.activated],
        "reached": [None if not np.isfinite(x) else x for x in tr.reached],
        "superseded": [bool(b) for b in tr.superseded],
        "events": [list(e) for e in tr.events],
        "summary": summary,
    }
    out = _write_json(args.out, obj)
    print(f"scenario     {scene.title}, GINA {'on' if gina else 'OFF'}")  # type: ignore[attr-defined]
    print(
        f"design       PCU {bd.pcu.verification.verdict}, "  # type: ignore[attr-defined]
        f"VCU {bd.vcu.verification.verdict}; s_u_max {bd.u_max:g} V"  # type: ignore[attr-defined]
    )
    for k in range(1, len(tr.set_points)):
        p = tr.set_points[k]
        when = "never" if np.isnan(tr.reached[k]) else f"{tr.reached[k]:.2f} s"
        if tr.superseded[k]:
            when = f"superseded at {tr.activated[k + 1]:.2f} s by set point {k + 2}"
        leg = "" if np.isnan(legs[k - 1]) else f" (leg {legs[k - 1]:.2f} s"
        if leg:
            s2 = settled[k - 1]
            leg += ")" if np.isnan(s2) else f"; within 2 % after {s2:.2f} s)"
        print(
            f"set point {k + 1}  x {p.x:g}, y {p.y:g}, "
            f"gamma {np.degrees(p.gamma):g} deg: activated {tr.activated[k]:.2f} s, "
            f"reached {when}{leg}"
        )
    used = [u for u in UNITS if UNITS.index(u) in set(tr.unit.tolist())]
    print(f"units        {', '.join(used)}")
    print(
        f"max |u|      {max_u:.4g} V (demanded {max_demand:.4g} V; the motors clip "
        "at 12 V)"
    )
    print(f"DA           max V/eta of the active unit = {ratio:.4g}")
    if tr.fell:
        print("FELL         the tilt left its limit")
    print(f"wrote        {out}")
    good = reached and not tr.fell and max_demand <= 12.0 and tr.in_da.all()
    return EXIT_OK if good else EXIT_UNVERIFIED


def _switched_json(sd: object) -> dict:
    """The Design JSON of a switched design (experiment III): ``levels`` holds one
    Design JSON per (Lyapunov function, member controller), each with its own
    ``verification``; ``switched`` the Lyapunov functions and the joint check."""
    from tsstudio.storage.validate import design_to_json

    levels = []
    for lv in sd.lyapunov:  # type: ignore[attr-defined]
        for c, d in zip(lv.controllers, lv.designs, strict=True):
            rec = design_to_json(d)
            rec.pop("project", None)
            rec.update(q=len(levels) + 1, lyapunov=lv.name, controller=int(c))
            levels.append(rec)
    joint = sd.joint  # type: ignore[attr-defined]
    return {
        "schema_version": 1,
        "kind": "switched",
        "plant": sd.spec.base.plant,  # type: ignore[attr-defined]
        "state_names": list(sd.state_names),  # type: ignore[attr-defined]
        "verdict": sd.verdict,  # type: ignore[attr-defined]
        "levels": levels,
        "switched": {
            "title": sd.spec.title,  # type: ignore[attr-defined]
            "gains": [g.tolist() for g in sd.gains],  # type: ignore[attr-defined]
            "lyapunov": [
                {
                    "name": lv.name,
                    "controllers": list(lv.controllers),
                    "P": lv.P.tolist(),
                    "eta": float(lv.eta),
                    "det_Q": lv.det_Q,
                    "alpha": float(lv.alpha),
                    "verdict": lv.verdict,
                }
                for lv in sd.lyapunov  # type: ignore[attr-defined]
            ],
            "joint": None
            if joint is None
            else {
                "status": joint.status,
                "message": joint.message,
                "alpha": joint.alpha,
            },
            "notes": list(sd.notes),  # type: ignore[attr-defined]
        },
    }


def _design_switched(spec: object, args: argparse.Namespace) -> int:
    from tsstudio.synthesis import switched

    with _cluster(args):
        t0 = time.perf_counter()
        sd = switched.synthesize_switched(spec)
        elapsed = time.perf_counter() - t0
    out = _write_json(args.out, _switched_json(sd))
    print(f"switched     {spec.title or spec.base.plant}")  # type: ignore[attr-defined]
    for lv in sd.lyapunov:
        print(
            f"  {lv.name}: controllers "
            f"{', '.join(str(c + 1) for c in lv.controllers)}, "
            f"alpha {lv.alpha:g}, det Q {lv.det_Q:.4g}, eta {lv.eta:.4g}, {lv.verdict}"
        )
        for d in lv.designs:
            print(f"      {d.verification.summary() if d.verification else '-'}")
    if sd.joint is not None:
        print(f"joint        {sd.joint.status}: {sd.joint.message}")
    print(f"verdict      {sd.verdict.upper()} (the worst Lyapunov function)")
    print(f"wrote        {out} ({elapsed:.2f} s)")
    ok = sd.verdict in ("certified", "sample-backed") and (
        args.require != "certified" or sd.verdict == "certified"
    )
    return EXIT_OK if ok else EXIT_UNVERIFIED


def _design_scene(scene: object, args: argparse.Namespace) -> int:
    from tsstudio.plants import acc

    rb = acc.rule_base()
    lo, hi = acc.epsilon_region()
    out = _write_json(
        args.out,
        {
            "schema_version": 1,
            "kind": "acc-scene",
            "scene": scene.kind,  # type: ignore[attr-defined]
            "modes": list(acc.MODES),
            "mode_text": dict(acc.MODE_TEXT),
            "rule_base": rb.rows(),
            "epsilon_region": {"lo": lo.tolist(), "hi": hi.tolist()},
            "note": scene.note,  # type: ignore[attr-defined]
        },
    )
    print(f"scene        {scene.title}")  # type: ignore[attr-defined]
    print("design       none: a hybrid automaton (no LMI design, no verdict)")
    print(f"modes        {', '.join(f'{m} {acc.MODE_TEXT[m]}' for m in acc.MODES)}")
    print(
        f"epsilon      x in [{lo[0]:.4g}, {hi[0]:.4g}] m, "
        f"v_r in [{lo[1]:.4g}, {hi[1]:.4g}] m/s"
    )
    print(f"note         {scene.note}")  # type: ignore[attr-defined]
    print(f"wrote        {out}")
    return EXIT_OK


def _is_tracking(spec: object) -> bool:
    from tsstudio.presets import TrackingScene

    return isinstance(spec, TrackingScene)


def _in_process(args: argparse.Namespace, what: str) -> None:
    """SpecError for --scheduler/--workers where ``what`` runs in this process
    only (the option would be ignored)."""
    choice = str(getattr(args, "scheduler", "none") or "none").strip().lower()
    if choice != "none" or getattr(args, "workers", 2) != 2:
        raise SpecError(
            f"--scheduler/--workers: {what} runs in this process (no batch work "
            "to distribute); leave them out"
        )


def _simulate_tracking(scene: object, args: argparse.Namespace) -> int:
    """``tsstudio simulate`` of a tracking preset: a LISA-GINA run (Ch. 10-12)."""
    from tsstudio.tracking.lisa_gina import settling_time

    _in_process(args, "a tracking run")

    if args.governor not in (None, "optimal", "none"):
        raise SpecError(
            f"--governor = {args.governor}: a tracking run uses GINA by Alg. 6.3.1 "
            "in the error domain ('optimal', the default) or none ('none')"
        )
    if args.t_end is not None and not 0 < args.t_end <= 600:
        raise SpecError(f"--t-end = {args.t_end:g} s: must be in (0, 600] s")
    if args.mc is not None:
        raise SpecError(
            "--mc: a tracking preset's error DA is verified with the pipeline's "
            "default Monte-Carlo runs; --mc is for set-point designs"
        )
    sc = scene.scenario()  # type: ignore[attr-defined]
    allocation = args.allocation or "lisa"
    gina = args.governor != "none"
    tr = sc.run(allocation=allocation, governor=gina, t_end=args.t_end)
    # the errors GINA shifts (span N): the cart position, the planar positions
    idx = [int(np.flatnonzero(sc.N[:, k])[0]) for k in range(sc.N.shape[1])]
    err = np.linalg.norm(tr.e[:, idx], axis=1)
    tol = 0.01 * float(err[0]) if err[0] > 0 else 1e-3
    settle = settling_time(tr.t, err, tol)
    outside, worst = tr.outside_da()

    def num(v: float) -> float | None:
        return None if not np.isfinite(v) else float(v)

    summary = {
        "scenario": sc.name,
        "allocation": allocation,
        "governor": gina,
        "alpha_L": sc.alpha_L,
        "alpha_L_thesis": num(sc.alpha_L_thesis),
        "alpha": sc.da.alpha,
        "eta0": sc.da.eta0,
        "verdict": sc.verdict,
        "error_model_verdict": sc.da.verdict,
        "error_model_kind": sc.da.kind,
        "between_margin": num(sc.da.between_margin)
        if sc.da.between_margin is not None
        else None,
        "verdict_reasons": list(sc.da.reasons),
        "lisa_condition": sc.lisa_condition,
        "c_one_time": num(tr.c_one_time()),
        "outside_da_until": num(outside),
        "max_V_over_eta": num(worst),
        "settling_time_1pct": num(settle),
        "peaks": {k: np.asarray(v).tolist() for k, v in tr.peaks.items()},
        "failure": tr.failure,
        "notes": list(sc.notes),
    }
    obj = tr.to_json()
    obj["alpha_t"] = np.interp(tr.t, sc.t, sc.alpha_t).tolist()
    obj["eta0_t"] = obj["eta"]
    obj["summary"] = summary
    out = _write_json(args.out, obj)
    names = ", ".join(sc.state_names[i] for i in idx)
    print(f"scenario     {scene.title}")  # type: ignore[attr-defined]
    print(
        f"run          allocation {allocation}, GINA {'on' if gina else 'OFF'}, "
        f"e0 = {np.round(tr.e[0], 4).tolist()}"
    )
    thesis = (
        f" (thesis-reported {sc.alpha_L_thesis:g})"
        if np.isfinite(sc.alpha_L_thesis)
        else ""
    )
    print(
        f"LISA         alpha_L = {sc.alpha_L:.4g}{thesis}; DA decay alpha = "
        f"{sc.da.alpha:.4g}, eta0 = {sc.da.eta0:.4g}"
    )
    held = sc.lisa_condition
    print(
        "LISA cond.   "
        + (
            f"holds: alpha {sc.da.alpha:.4g} > alpha_L {sc.alpha_L:.4g} (Thm 11.2.1)"
            if held
            else f"NOT met: alpha {sc.da.alpha:.4g} <= alpha_L {sc.alpha_L:.4g}; "
            "E(P, eta0(t)) is not proven (Thm 10.4.1): GINA uses the largest "
            "level V' <= -alpha V keeps invariant"
        )
    )
    covers = [r for r in sc.da.reasons if r.startswith("covers:")]
    print(
        f"error DA     {sc.da.verdict} on the error model"
        + (f" ({covers[0]})" if covers else "")
    )
    if sc.da.between_margin is not None:
        bm = sc.da.between_margin
        print(
            f"between      samples of the LO model: the decay claim "
            f"{'holds' if bm >= 0 else 'FAILS'} on the true linearisation "
            f"(spare decay {bm:.3g} 1/s, sampled)"
        )
    print(f"verdict      {sc.verdict} (the tracking design, on the plant)")
    c1 = tr.c_one_time()
    if not gina:
        print("GINA         off (--governor none)")
    elif np.isfinite(c1):
        print(f"GINA         c = 1 at {c1:.3f} s")
    else:
        print("GINA         c never reaches 1")
    if np.isfinite(outside):
        print(
            "DA check     FAILS: the error lies outside E(P, eta(t)) around e_t* "
            f"(0 without GINA) until t = {outside:.3f} s (max V/eta = {worst:.3g}); "
            "no guarantee covers this run"
        )
    else:
        print(
            "DA check     holds: the error stays in E(P, eta(t)) around e_t* at "
            f"every recorded step (max V/eta = {worst:.3g})"
        )
    print(
        f"error        |{names}| within 1 % of its start for good after "
        + (f"{settle:.3f} s" if np.isfinite(settle) else "never")
    )
    for k, v in tr.peaks.items():
        print(f"peak {k:<11} {np.round(np.asarray(v), 3).tolist()}")
    for line in sc.notes:
        print(f"note         {line}")
    if tr.failure:
        print(f"FAILED       {tr.failure}")
    print(f"wrote        {out}")
    order = ("unverified", "refuted", "sample-backed", "certified")
    if order.index(sc.verdict) < order.index(args.require):
        print(
            f"tsstudio: warning: the tracking design is {sc.verdict}, below "
            f"--require {args.require}",
            file=sys.stderr,
        )
        return EXIT_UNVERIFIED
    if np.isfinite(outside):
        print(
            "tsstudio: warning: the error lay outside the DA E(P, eta(t)) until "
            f"t = {outside:.3f} s: the run is not covered by the design",
            file=sys.stderr,
        )
        return EXIT_UNVERIFIED
    if not np.isfinite(settle):
        print(
            "tsstudio: warning: the error was not removed within the run "
            f"(t_end = {float(tr.t[-1]):g} s)",
            file=sys.stderr,
        )
        return EXIT_UNVERIFIED
    return EXIT_OK if not tr.failure else EXIT_UNVERIFIED


def _not_trajectory(spec: object, arg: str, what: str) -> None:
    """SpecError when ``spec`` is a trajectory preset (planned, not designed), or
    a tracking preset where the command is not ``simulate``."""
    from tsstudio.presets import TrackingScene, TrajectoryScene

    if isinstance(spec, TrajectoryScene):
        raise SpecError(
            f"SPEC {arg!r}: a trajectory preset (Ch. 8), nothing to {what}; "
            f"use 'tsstudio trajectory {getattr(spec, 'name', '') or arg}'"
        )
    if isinstance(spec, TrackingScene) and what != "simulate":
        raise SpecError(
            f"SPEC {arg!r}: a tracking preset (Ch. 10-12), its error DA is designed "
            f"and run together; use 'tsstudio simulate {arg}'"
        )


def _single(spec: object, arg: str, what: str) -> None:
    """SpecError when ``spec`` is not a single design and the command takes one."""
    from tsstudio.synthesis.design import DesignSpec
    from tsstudio.synthesis.nested import NestedSpec

    _not_trajectory(spec, arg, what)
    if isinstance(spec, NestedSpec):
        raise SpecError(
            f"SPEC {arg!r}: a nested design (Alg. 4.2.1, {spec.zeta} levels); "
            f"'{what}' takes a single design (use 'tsstudio design {arg}')"
        )
    if not isinstance(spec, DesignSpec):
        kind = (
            "a scene without an LMI design"
            if _is_scene(spec)
            else "a Ballbot scene (three units)"
            if _is_ballbot(spec)
            else "a switched design"
        )
        raise SpecError(
            f"SPEC {arg!r}: {kind}; '{what}' takes a single design "
            f"(use 'tsstudio design {arg}' or 'tsstudio simulate {arg}')"
        )


def _sweep_paths(out: str) -> tuple[Path, Path]:
    base = Path(out)
    if base.suffix.lower() in (".csv", ".json"):
        base = base.with_suffix("")
    if not base.name:
        raise SpecError(f"--out {out!r}: needs a file name")
    return base.with_name(base.name + ".csv"), base.with_name(base.name + ".json")


def _cmd_sweep(args: argparse.Namespace) -> int:
    from tsstudio.storage.store import write_csv
    from tsstudio.storage.validate import design_to_json, load_spec, spec_to_json
    from tsstudio.synthesis.sweep import Sweep, parse_param, run_sweep

    spec = load_spec(args.spec)
    _single(spec, args.spec, "sweep")
    spec = _overrides(spec, args)
    name, values = parse_param(args.param, spec)
    paths = _sweep_paths(args.out) if args.out is not None else None
    with _cluster(args) as client:
        where = (
            "in this process"
            if client is None
            else f"on dask ({len(client.nthreads())} workers)"
        )
        sweep = run_sweep(spec, name, values)

    def num(v: float) -> float | None:
        return float(v) if np.isfinite(v) else None

    if paths is not None:
        csv_path, json_path = paths
        rows = sweep.rows()
        # the JSON first: a refused write leaves both files as they were
        _write_json(
            str(json_path),
            {
                "schema_version": 1,
                "param": name,
                "values": [float(v) for v in values],
                "columns": list(Sweep.COLUMNS),
                "wall_s": sweep.wall_s,
                "project": spec_to_json(spec),
                "points": [
                    {
                        **r,
                        "det_Q": num(r["det_Q"]),
                        "eta": num(r["eta"]),
                        "solve_s": num(r["solve_s"]),
                        "design": None
                        if p.design is None
                        else design_to_json(p.design),
                    }
                    for r, p in zip(rows, sweep.points, strict=True)
                ],
            },
        )
        try:
            write_csv(csv_path, Sweep.COLUMNS, rows)
        except OSError as err:
            raise SpecError(
                f"--out {str(csv_path)!r}: cannot write: {err.strerror}"
            ) from None

    def fmt(v: float) -> str:
        return f"{v:.6g}" if np.isfinite(v) else "-"

    print(f"{name:<12} {'det Q':>14} {'eta':>10}  {'verdict':<14} {'time s':>8}  error")
    for p in sweep.points:
        print(
            f"{p.value:<12.6g} {fmt(p.det_Q):>14} {fmt(p.eta):>10}  "
            f"{p.verdict:<14} {fmt(p.solve_s):>8}  {p.error or ''}"
        )
    print(f"{len(sweep.points)} points in {sweep.wall_s:.2f} s {where}")
    if paths is not None:
        print(f"wrote        {paths[0]}, {paths[1]}")
    failed = sum(p.error is not None for p in sweep.points)
    return EXIT_INFEASIBLE if failed == len(sweep.points) else EXIT_OK


def _out_name(path: str) -> None:
    """SpecError for an --out without a file name ('' or a folder)."""
    if not path or not Path(path).name or path.endswith(("/", "\\")):
        raise SpecError(f"--out {path!r}: needs a file name")


def _out_file(path: str) -> None:
    """SpecError, before any work, for an --out file that cannot be written: no
    file name, an existing folder, or a folder on the way that is a file."""
    _out_name(path)
    p = Path(path)
    if p.is_dir():
        raise SpecError(f"--out {path!r}: is a folder; give a file name")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise SpecError(f"--out {path!r}: {str(parent)!r} is not a folder")
            break


def _check_out(args: argparse.Namespace) -> None:
    """Every command's --out checked before it runs (nothing is computed for an
    output that could not be written)."""
    out = getattr(args, "out", None)
    if args.cmd == "export":
        if not out:
            raise SpecError(f"--out {out!r}: needs a folder name")
        if Path(out).exists() and not Path(out).is_dir():
            raise SpecError(f"--out {out!r}: exists and is not a folder")
    elif args.cmd == "sweep":
        if out is not None:
            for p in _sweep_paths(out):
                _out_file(str(p))
    elif out is not None:
        _out_file(out)


def _write_json(path: str, obj: object) -> Path:
    from tsstudio.storage.store import write_json

    _out_name(path)
    try:
        return write_json(path, obj)
    except OSError as err:
        raise SpecError(f"--out {path!r}: cannot write: {err.strerror}") from None


def _cmd_simulate(args: argparse.Namespace) -> int:
    from tsstudio.setpoint.scenario import run_scenario, summarize
    from tsstudio.storage.validate import load_project
    from tsstudio.synthesis.pipeline import synthesize

    spec, scenario = load_project(args.spec)
    _not_trajectory(spec, args.spec, "simulate")
    if _is_tracking(spec):
        return _simulate_tracking(spec, args)
    if args.allocation is not None:
        from tsstudio.presets import tracking_names

        raise SpecError(
            f"--allocation: only for the tracking presets "
            f"({', '.join(tracking_names())}), not {args.spec!r}"
        )
    if _is_ballbot(spec):
        return _simulate_ballbot(spec, args)
    if _is_scene(spec):
        return _simulate_scene(spec, args)
    if _is_switched(spec):
        return _simulate_switched(_overrides(spec, args), args)
    _single(spec, args.spec, "simulate")
    if scenario is None:
        raise SpecError(
            f"SPEC {args.spec!r}: has no scenario (add a 'scenario' object)"
        )
    changes = {}
    if args.governor is not None:
        changes["governor"] = args.governor
    if args.t_end is not None:
        if not 0 < args.t_end <= 600:
            raise SpecError(f"--t-end = {args.t_end:g} s: must be in (0, 600] s")
        changes["t_end"] = args.t_end
    scenario = scenario.replace(**changes) if changes else scenario
    spec = _overrides(spec, args)
    with _cluster(args):
        design = synthesize(spec)
    if not _meets(design, args.require):
        print(
            f"tsstudio: warning: the design is {design.verification.summary()}",
            file=sys.stderr,
        )
    trace = run_scenario(design, scenario)
    summ = summarize(design, scenario, trace)
    out = _write_json(
        args.out,
        {
            "t": trace.t.tolist(),
            "x": trace.x.tolist(),
            "u": trace.u.tolist(),
            "v": trace.v.tolist(),
            "x_t": trace.x_t.tolist(),
            "c": trace.c.tolist(),
            "state_names": list(trace.state_names),
            "events": summ["events"],
            "summary": {k: v for k, v in summ.items() if k != "events"},
            "design": {"det_Q": design.det_Q, "eta": design.eta, "alpha": design.alpha},
        },
    )

    def fmt(v: object) -> str:
        return "-" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))

    print(
        f"scenario     {scenario.governor}: x0 = {np.round(scenario.x0, 4).tolist()} "
        f"-> x_d = {np.round(scenario.x_d, 4).tolist()}, {scenario.t_end:g} s"
    )
    print(
        f"design       det Q = {design.det_Q:.5g}, eta = {design.eta:.4g}, "
        f"{design.verification.summary() if design.verification else ''}"
    )
    print(f"x_t* = x_d*  at t = {fmt(summ['t_reach'])} s")
    print(f"settling     {fmt(summ['settling_time'])} s (V_x_d / eta <= 1 %)")
    print(f"max |u|      {', '.join(f'{v:.4g}' for v in summ['max_abs_u'])}")
    print(f"max |u_dot|  {', '.join(f'{v:.4g}' for v in summ['max_abs_udot'])}")
    for k, v in summ["max_abs_premise"].items():
        label = f"max |{k}|"
        print(f"{label:<12} {v:.4g}")
    print(f"violations   {'; '.join(summ['violations']) or 'none'}")
    print(f"final error  {fmt(summ['final_error'])}")
    print(f"wrote        {out}")
    good = summ["converged"] and not summ["violations"]
    return EXIT_OK if good and _meets(design, args.require) else EXIT_UNVERIFIED


def _trace_json(trace: object) -> dict:
    """The trace fields every run writes, ``mode`` etc. where the run has them."""

    def lst(a: object) -> object:
        return None if a is None else np.asarray(a).tolist()

    tr = trace
    return {
        "t": lst(tr.t),  # type: ignore[attr-defined]
        "x": lst(tr.x),  # type: ignore[attr-defined]
        "u": lst(tr.u),  # type: ignore[attr-defined]
        "v": lst(tr.v),  # type: ignore[attr-defined]
        "x_t": lst(tr.x_t),  # type: ignore[attr-defined]
        "state_names": list(tr.state_names),  # type: ignore[attr-defined]
        "mode": lst(tr.mode),  # type: ignore[attr-defined]
        "mode_names": list(tr.mode_names),  # type: ignore[attr-defined]
        "blend": lst(tr.blend),  # type: ignore[attr-defined]
        "switches": [list(s) for s in tr.switches],  # type: ignore[attr-defined]
    }


def _shortened(schedule: object, t_end: float) -> object:
    """The set-point schedule cut at ``t_end`` (a ramp ends where it is then)."""
    import dataclasses

    segs = []
    for t0, t1, a, b in schedule.segments:  # type: ignore[attr-defined]
        if t0 >= t_end:
            break
        if t1 > t_end:
            b = a + (b - a) * (t_end - t0) / (t1 - t0)
            t1 = t_end
        segs.append((t0, t1, a, b))
    return dataclasses.replace(schedule, segments=tuple(segs))  # type: ignore[type-var]


def _simulate_switched(spec: object, args: argparse.Namespace) -> int:
    import dataclasses

    from tsstudio.presets import get_preset, preset_names
    from tsstudio.setpoint import exp3
    from tsstudio.synthesis import switched

    scenario = None
    if args.spec in preset_names():
        scenario = get_preset(args.spec).switched_scenario
    scenario = scenario or exp3.Exp3Scenario()
    if args.governor not in (None, "curve"):
        raise SpecError(
            f"--governor = {args.governor}: experiment III runs GINA by Alg. 6.5.1 "
            "('curve')"
        )
    if args.t_end is not None:
        if not 0 < args.t_end <= 600:
            raise SpecError(f"--t-end = {args.t_end:g} s: must be in (0, 600] s")
        sched = _shortened(scenario.schedule, args.t_end)
        scenario = dataclasses.replace(scenario, schedule=sched)
    with _cluster(args):
        sd = switched.synthesize_switched(spec)
    if sd.verdict not in ("certified", "sample-backed"):
        print(
            f"tsstudio: warning: the switched design is {sd.verdict}", file=sys.stderr
        )
    run = exp3.run_exp3(sd, scenario)
    tr = run.trace
    problems = exp3.lyapunov_check(run, scenario.schedule)
    dv, du = exp3.switch_jumps(run, sd)
    u_max = float(np.max(spec.base.u_max))  # type: ignore[attr-defined]
    max_u = float(np.max(np.abs(tr.u))) if tr.u.size else 0.0
    da_max = float(np.max(run.da_ratio))
    summary = {
        "lyapunov_check": problems,
        "max_abs_u": max_u,
        "u_max": u_max,
        "max_da_ratio": da_max,
        "switches": len(tr.switches),
        "lyapunov_switches": [list(s) for s in run.lyapunov_switches],
        "switch_jump_dv": dv,
        "switch_jump_du": du,
        "final_error": float(abs(tr.x[-1, 1] - run.x_d[-1])),
    }
    obj = {
        **_trace_json(tr),
        "lyapunov": run.lyapunov.tolist(),
        "lyapunov_names": list(run.lyapunov_names),
        "da_ratio": run.da_ratio.tolist(),
        "x_d": run.x_d.tolist(),
        "summary": summary,
        "design": {
            "verdict": sd.verdict,
            "lyapunov": [
                {
                    "name": lv.name,
                    "det_Q": lv.det_Q,
                    "eta": lv.eta,
                    "verdict": lv.verdict,
                }
                for lv in sd.lyapunov
            ],
        },
    }
    out = _write_json(args.out, obj)
    names = tr.mode_names
    used = sorted({names[int(m)] for m in tr.mode}) if tr.mode is not None else []
    print(
        f"scenario     experiment III, {scenario.schedule.t_end:g} s, "
        f"smoothing {scenario.smoothing}"
    )
    print(
        f"design       {sd.verdict}: "
        + ", ".join(f"{lv.name} {lv.verdict}" for lv in sd.lyapunov)
    )
    print(f"modes        {', '.join(used)}; {len(tr.switches)} switches")
    print(f"max |u|      {max_u:.4g} (u_max {u_max:g})")
    print(f"valid DA     max V/eta of the active V = {da_max:.4g}")
    held = "holds at every switch" if not problems else "; ".join(problems)
    print(f"Thm 4.3.1    {held}")
    print(f"switch jump  max |dv| {dv:.4g}, |du| {du:.4g}")
    print(f"final error  {summary['final_error']:.4g} m")
    print(f"wrote        {out}")
    good = not problems and max_u <= u_max * (1 + 1e-9) and da_max <= 1 + 1e-6
    meets = sd.verdict == "certified" or (
        args.require != "certified" and sd.verdict == "sample-backed"
    )
    return EXIT_OK if good and meets else EXIT_UNVERIFIED


def _simulate_scene(scene: object, args: argparse.Namespace) -> int:
    from tsstudio.plants import acc

    if args.governor is not None:
        raise SpecError("--governor: the ACC scenes have no reference governor")
    t_end = scene.t_end if args.t_end is None else args.t_end  # type: ignore[attr-defined]
    if not 0 < t_end <= 7200:
        raise SpecError(f"--t-end = {t_end:g} s: must be in (0, 7200] s")
    run = acc.simulate_automaton if scene.kind == "automaton" else acc.simulate_rfs  # type: ignore[attr-defined]
    tr = run(scene.x0, t_end)  # type: ignore[attr-defined]
    st = acc.stats(tr)
    obj = {
        **_trace_json(tr),
        "summary": {
            "max_abs_acc": st.max_acc,
            "max_jump": st.max_jump,
            "mean_jump": st.mean_jump,
            "rms_acc": st.rms_acc,
            "x_range": list(st.x_range),
            "v_range": list(st.v_range),
            "inside_epsilon_region": st.inside,
            "switches": len(tr.switches),
            "failure": tr.failure,
        },
    }
    out = _write_json(args.out, obj)
    print(f"scenario     {scene.title}, {t_end:g} s from x0 = {list(scene.x0)}")  # type: ignore[attr-defined]
    print(
        f"max |v_r'|   {st.max_acc:.4g} m/s^2 (largest jump {st.max_jump:.4g}, "
        f"mean jump {st.mean_jump:.4g}, rms {st.rms_acc:.4g})"
    )
    print(f"x range      [{st.x_range[0]:.5g}, {st.x_range[1]:.5g}] m")
    print(f"v_r range    [{st.v_range[0]:.4g}, {st.v_range[1]:.4g}] m/s")
    print(f"epsilon      {'inside' if st.inside else 'NOT inside'} the region")
    print(f"switches     {len(tr.switches)}")
    print(f"wrote        {out}")
    return EXIT_OK if not tr.failure else EXIT_UNVERIFIED


def _cmd_export(args: argparse.Namespace) -> int:
    from tsstudio.setpoint.scenario import run_scenario, summarize
    from tsstudio.storage.bundle import export_bundle
    from tsstudio.storage.validate import load_project
    from tsstudio.synthesis.pipeline import synthesize

    spec, scenario = load_project(args.spec)
    _single(spec, args.spec, "export")
    spec = _overrides(spec, args)
    with _cluster(args):
        design = synthesize(spec)
    trace = summary = None
    if scenario is not None:
        trace = run_scenario(design, scenario)
        summary = summarize(design, scenario, trace)
    out = export_bundle(args.out, design, scenario, trace, summary)
    print(
        f"design       det Q = {design.det_Q:.6g}, eta = {design.eta:.4g}, "
        f"{design.verification.summary()}"
    )
    print(f"wrote        {out}/ ({', '.join(sorted(p.name for p in out.iterdir()))})")
    return EXIT_OK if _meets(design, args.require) else EXIT_UNVERIFIED


def _cmd_verify_bundle(args: argparse.Namespace) -> int:
    from tsstudio.storage.bundle import verify_bundle

    diffs = verify_bundle(args.dir)
    if diffs:
        print("NOT reproduced:")
        for d in diffs:
            print(f"  - {d}")
        return EXIT_UNVERIFIED
    print("reproduced within tolerance")
    return EXIT_OK


def _cmd_serve(args: argparse.Namespace) -> int:
    from tsstudio.app import Studio
    from tsstudio.presets import preset_names
    from tsstudio.storage.validate import load_spec

    preset, spec = "pendulum/exp-1", None
    if args.project:
        if args.project in preset_names():
            preset = args.project
        else:
            spec = load_spec(args.project)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(
            f"tsstudio: warning: serving on {args.host}: the studio is reachable from "
            "other machines and has no authentication",
            file=sys.stderr,
        )
    from tsstudio.storage.store import Store

    try:
        store = Store(args.store)
    except OSError as err:
        raise SpecError(f"--store {args.store!r}: {err.strerror}") from None
    local = args.scheduler.lower() in ("local", "none")
    studio = Studio(
        host=args.host,
        port=args.port,
        preset=preset,
        spec=spec,
        store=store,
        scheduler=None if local else args.scheduler,
        workers=0 if args.scheduler.lower() == "none" else args.workers,
    )
    print(
        f"TS Studio on http://{args.host}:{studio.port}  (projects in {store.root}; "
        "Ctrl-C stops it)",
        flush=True,
    )
    try:
        while True:
            time.sleep(3600)
    finally:
        studio.stop()


def _write_trajectory(path: str, obj: object) -> None:
    """The trajectory JSON at ``path``, written as every --out is (atomic)."""
    print(f"wrote        {_write_json(path, obj)}")


def _cmd_trajectory(args: argparse.Namespace) -> int:
    """``tsstudio trajectory``: a trajectory preset, planned by ``tracking.plan``."""

    from tsstudio.presets import TrajectoryScene, get_preset, trajectory_names
    from tsstudio.tracking.plan import plan

    if args.spec not in trajectory_names():
        raise SpecError(
            f"SPEC {args.spec!r}: not a trajectory preset "
            f"({', '.join(trajectory_names())})"
        )
    if args.budget is not None and not args.optimise:
        raise SpecError("--budget: the optimiser's budget, given without --optimise")
    budget = 1.0 if args.budget is None else args.budget
    if not (np.isfinite(budget) and 0.0 < budget <= 600.0):
        raise SpecError(f"--budget = {budget:g} s: must be in (0, 600] s")
    pre = get_preset(args.spec)
    scene = pre.spec
    assert isinstance(scene, TrajectoryScene)
    if args.optimise and scene.kind == "vtol-evasive":
        raise SpecError(
            "--optimise: a single rest-to-rest piece has no waypoint velocities to "
            "optimise (its BISECT time is already on the limit)"
        )
    t_start = time.perf_counter()
    p = plan(scene, optimise=args.optimise, budget=budget)
    elapsed = time.perf_counter() - t_start
    print(pre.title)
    print(f"method       {p.method}")
    print(f"total time   {p.total_time:.4f} s")
    t0 = 0.0
    for k, end in enumerate(p.piece_ends, start=1):
        print(
            f"piece {k}      {t0:9.4f} -> {end:9.4f} s (duration {end - t0:.4f} s)"
        )
        t0 = float(end)
    for i, (g, v) in enumerate(zip(p.waypoints, p.velocities, strict=True)):
        print(
            f"waypoint {i}   Gamma = {np.round(g, 4).tolist()} m, "
            f"velocity = {np.round(v, 4).tolist()} m/s"
        )
    print(
        "peak use     "
        + ", ".join(
            f"{n} {r:.3f}" for n, r in zip(p.constraint_names, p.peak, strict=True)
        )
    )
    if "peaks" in p.json:
        print(
            "peaks        "
            + ", ".join(f"{n} {v:.4g}" for n, v in p.json["peaks"].items())
        )
    for line in p.notes:
        print(f"note         {line}")
    print(f"compute time {elapsed:.3f} s")
    if args.out is not None:
        obj = dict(p.json)
        obj["compute_time"] = elapsed
        _write_trajectory(args.out, obj)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tsstudio`` console script."""
    logging.basicConfig(level=logging.WARNING, format="tsstudio: %(message)s")
    warnings.filterwarnings("ignore", module="cvxpy")
    args = _parser().parse_args(argv)
    try:
        _check_out(args)
        if args.cmd == "presets":
            from tsstudio.presets import preset_names

            print("\n".join(preset_names()))
            return EXIT_OK
        if args.cmd == "design":
            return _cmd_design(args)
        if args.cmd == "serve":
            return _cmd_serve(args)
        if args.cmd == "simulate":
            return _cmd_simulate(args)
        if args.cmd == "export":
            return _cmd_export(args)
        if args.cmd == "verify-bundle":
            return _cmd_verify_bundle(args)
        if args.cmd == "sweep":
            return _cmd_sweep(args)
        if args.cmd == "trajectory":
            return _cmd_trajectory(args)
    except SpecError as err:
        print(f"tsstudio: error: {err}", file=sys.stderr)
        return EXIT_SPEC
    except InfeasibleError as err:
        print(f"tsstudio: {err.label}: {err}", file=sys.stderr)
        return EXIT_INFEASIBLE
    except ClusterError as err:
        print(f"tsstudio: error: {err}", file=sys.stderr)
        return EXIT_SPEC
    except KeyboardInterrupt:
        print("tsstudio: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001 - the CLI promises no tracebacks
        msg = str(err).splitlines()[0] if str(err) else ""
        print(f"tsstudio: internal error: {type(err).__name__}: {msg}", file=sys.stderr)
        return EXIT_INTERNAL
    return EXIT_SPEC


if __name__ == "__main__":
    raise SystemExit(main())
