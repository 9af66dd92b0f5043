"""The ``tsstudio`` command line.

Exit codes: 0 success; 2 bad input (one line on stderr naming the field);
3 infeasible design (naming the LMI family); 4 a design was produced but its
verdict is below ``--require`` (certified > sample-backed > refuted; default
sample-backed), or the scenario left a limit or did not converge (``simulate``);
1 an internal error (one line).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
import warnings
from pathlib import Path

import numpy as np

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
    d.add_argument("--backend", choices=("clarabel", "cvxpy"), help="LMI solver path")
    _require(d)
    sm = sub.add_parser("simulate", help="design, then run the set-point scenario")
    sm.add_argument("spec", metavar="SPEC", help="a preset name or a project JSON file")
    sm.add_argument(
        "--governor",
        choices=("optimal", "single-level", "fuzzy", "curve", "none"),
        help="GINA strategy (default: SPEC's)",
    )
    sm.add_argument("--t-end", type=float, help="simulated time [s]")
    sm.add_argument(
        "--out", default="trace.json", help="trace JSON (default trace.json)"
    )
    sm.add_argument("--mc", type=_positive_int, help="Monte-Carlo runs of the design")
    _require(sm)
    ex = sub.add_parser("export", help="design (and scenario), then write a bundle")
    ex.add_argument("spec", metavar="SPEC", help="a preset name or a project JSON file")
    ex.add_argument("--out", required=True, help="bundle folder (new or empty)")
    ex.add_argument("--mc", type=_positive_int, help="Monte-Carlo runs of the design")
    _require(ex)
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
    return p


def _summary(design: object) -> str:
    from tsstudio.synthesis.design import Design

    assert isinstance(design, Design)
    s = design.solver
    lines = [
        f"plant        {design.spec.plant}",
        f"states       {', '.join(design.state_names)}",
        "uod          "
        + ", ".join(f"|{k}| <= {v[1]:.4g}" for k, v in design.uod.items()),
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


def _cmd_design(args: argparse.Namespace) -> int:
    from tsstudio.storage.validate import MC_RUNS, SAMPLES, design_to_json, load_spec
    from tsstudio.synthesis.pipeline import synthesize

    spec = load_spec(args.spec)
    changes = {}
    if args.samples is not None:
        if not SAMPLES[0] <= args.samples <= SAMPLES[1]:
            raise SpecError(
                f"--samples = {args.samples}: must be in [{SAMPLES[0]}, {SAMPLES[1]}]"
            )
        changes["samples"] = args.samples
    if args.mc is not None:
        if not MC_RUNS[0] <= args.mc <= MC_RUNS[1]:
            lo, hi = MC_RUNS
            raise SpecError(f"--mc = {args.mc}: must be in [{lo}, {hi}]")
        changes["mc_runs"] = args.mc
    if args.backend is not None:
        changes["backend"] = args.backend
    spec = spec.replace(**changes) if changes else spec
    t0 = time.perf_counter()
    design = synthesize(spec)
    elapsed = time.perf_counter() - t0
    out = _write_json(args.out, design_to_json(design))
    print(_summary(design))
    print(f"wrote        {out} ({elapsed:.2f} s)")
    return EXIT_OK if _meets(design, args.require) else EXIT_UNVERIFIED


def _write_json(path: str, obj: object) -> Path:
    from tsstudio.storage.store import write_json

    try:
        return write_json(path, obj)
    except OSError as err:
        raise SpecError(f"--out {path!r}: cannot write: {err.strerror}") from None


def _cmd_simulate(args: argparse.Namespace) -> int:
    from tsstudio.setpoint.scenario import run_scenario, summarize
    from tsstudio.storage.validate import load_project
    from tsstudio.synthesis.pipeline import synthesize

    spec, scenario = load_project(args.spec)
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
    if args.mc is not None:
        spec = spec.replace(mc_runs=args.mc)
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


def _cmd_export(args: argparse.Namespace) -> int:
    from tsstudio.setpoint.scenario import run_scenario, summarize
    from tsstudio.storage.bundle import export_bundle
    from tsstudio.storage.validate import load_project
    from tsstudio.synthesis.pipeline import synthesize

    spec, scenario = load_project(args.spec)
    if args.mc is not None:
        spec = spec.replace(mc_runs=args.mc)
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
    studio = Studio(
        host=args.host, port=args.port, preset=preset, spec=spec, store=store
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


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tsstudio`` console script."""
    logging.basicConfig(level=logging.WARNING, format="tsstudio: %(message)s")
    warnings.filterwarnings("ignore", module="cvxpy")
    args = _parser().parse_args(argv)
    try:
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
    except SpecError as err:
        print(f"tsstudio: error: {err}", file=sys.stderr)
        return EXIT_SPEC
    except InfeasibleError as err:
        print(f"tsstudio: infeasible: {err}", file=sys.stderr)
        return EXIT_INFEASIBLE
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
