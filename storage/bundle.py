"""Export bundles that others can open and reproduce.

A bundle folder holds project.json (schema 2), design.json, the gains as CSV
and npz, the trace as CSV (with a scenario), a self-contained report.html,
reproduce.py (needs only TS Studio) and manifest.json with SHA-256 hashes.
``verify_bundle`` checks the hashes, re-runs the design from project.json and
reports every difference beyond tolerance.
"""

from __future__ import annotations

import base64
import hashlib
import html
import io
import json
import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from tsstudio.errors import SpecError
from tsstudio.storage.store import write_json

__all__ = ["TOLERANCES", "export_bundle", "verify_bundle"]

TOLERANCES = {"det_Q": 1e-4, "P": 1e-4, "eta": 1e-9}
"""Relative tolerances of verify_bundle (same solver and seeds reproduce to ~1e-9)."""
REQUIRED = frozenset(
    {"project.json", "design.json", "gains.csv", "gains.npz"}
    | {"report.html", "reproduce.py"}
)
"""Files every bundle has; the manifest cannot drop them from the check."""

REPRODUCE = '''"""Reproduce this bundle's design with TS Studio: python reproduce.py"""

import sys
from pathlib import Path

from tsstudio.storage.bundle import verify_bundle

differences = verify_bundle(Path(__file__).resolve().parent)
if differences:
    print("NOT reproduced:")
    for d in differences:
        print("  -", d)
    sys.exit(1)
print("reproduced within tolerance")
'''


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _figure_png(fig: Any) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _figures(design: Any, trace: Any | None) -> list[tuple[str, str]]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = []
    names = design.state_names
    Q = design.Q
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax, (i, j) in zip(axes, [(0, 1), (1, min(2, len(names) - 1))], strict=True):
        S = Q[np.ix_([i, j], [i, j])]
        L = np.linalg.cholesky(0.5 * (S + S.T))
        th = np.linspace(0, 2 * np.pi, 200)
        pts = L @ np.vstack([np.cos(th), np.sin(th)])
        ax.fill(pts[0], pts[1], alpha=0.3, label="DA projection")
        Pij = design.P[np.ix_([i, j], [i, j])]
        Ls = np.linalg.cholesky(design.eta * np.linalg.inv(Pij))
        sec = Ls @ np.vstack([np.cos(th), np.sin(th)])
        ax.plot(sec[0], sec[1], "b-", lw=1, label="section")
        ax.set_xlabel(names[i])
        ax.set_ylabel(names[j])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    out.append(("Domain of attraction: projections and sections", _figure_png(fig)))
    plt.close(fig)
    if trace is not None:
        fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
        for k, n in enumerate(trace.state_names[: design.loop.n]):
            axes[0].plot(trace.t, trace.x[:, k], label=n)
        axes[0].legend(fontsize=7, ncol=4)
        axes[0].grid(alpha=0.3)
        axes[1].plot(trace.t, trace.u[:, 0], label="u")
        u_max = float(design.spec.u_max[0])
        axes[1].axhline(u_max, color="r", ls="--", lw=0.8)
        axes[1].axhline(-u_max, color="r", ls="--", lw=0.8)
        if trace.c is not None:
            ax2 = axes[1].twinx()
            ax2.plot(trace.t, trace.c, "C1", label="c")
            ax2.set_ylabel("GINA c")
        axes[1].set_xlabel("t [s]")
        axes[1].grid(alpha=0.3)
        out.append(("Scenario: states, input and GINA c(t)", _figure_png(fig)))
        plt.close(fig)
    return out


def _report(design: Any, summary: dict | None, figures: list[tuple[str, str]]) -> str:
    spec = design.spec
    ver = design.verification
    esc = html.escape

    def row(k: str, v: Any) -> str:
        return f"<tr><th>{esc(str(k))}</th><td>{esc(str(v))}</td></tr>"

    limits = [
        row("UoD", design.uod_text().replace("<=", "≤")),
        row("u_max", spec.u_max.tolist()),
        row("u̇_max", None if spec.udot_max is None else spec.udot_max.tolist()),
        row("τ", None if spec.tau is None else spec.tau.tolist()),
        row("state limits", spec.x_max or "none"),
        row("decay rate α", design.alpha),
    ]
    lmis = "".join(row(k, f"{v} LMIs") for k, v in design.families.items())
    results = [
        row("det Q", f"{design.det_Q:.6g}"),
        row("η", design.eta),
        row(
            "solver",
            f"{design.solver.name}: {design.solver.status} "
            f"({design.solver.iterations} iterations)",
        ),
        row("Alg. 3.2.1 part 2", design.level.stop),
    ]
    verif = (
        []
        if ver is None
        else [
            row("verdict", ver.verdict),
            row("reasons", "; ".join(ver.reasons)),
            row("certified level", f"{ver.certified_level:.4g}"),
            row("certificate margin", f"{ver.min_margin:.3g} ({ver.binding})"),
            row(
                "V̇ < 0 on samples",
                f"{ver.vdot_samples}: {ver.vdot_ok} "
                f"(max V̇/V = {ver.vdot_max_ratio:.3g})",
            ),
            row("Monte-Carlo", f"{ver.mc_violations} of {ver.mc_runs} runs violated"),
        ]
    )
    gains = "".join(
        f"<tr><th>F{j + 1}</th><td>{esc(np.array2string(F, precision=4))}</td></tr>"
        for j, F in enumerate(design.gains[:16])
    )
    scen = (
        ""
        if summary is None
        else (
            "<h2>Scenario</h2><table>"
            + "".join(row(k, v) for k, v in summary.items() if k != "events")
            + "</table>"
        )
    )
    figs = "".join(
        f'<figure><img alt="{esc(t)}" src="data:image/png;base64,{b}">'
        f"<figcaption>{esc(t)}</figcaption></figure>"
        for t, b in figures
    )
    plant = design.model.plant
    title = spec.title or (plant.title if plant else "T-S vertex model")
    return f"""<!doctype html><html><head><meta charset="utf-8">
<title>TS Studio report: {esc(title)}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;color:#222}}
table{{border-collapse:collapse;margin:0.5em 0}}th,td{{border:1px solid #ccc;
padding:0.2em 0.6em;text-align:left;vertical-align:top}}th{{background:#f4f4f4}}
img{{max-width:100%}}</style></head><body>
<h1>{esc(title)}</h1>
<p>Plant: {esc(spec.plant)} ({esc(plant.source if plant else "vertex model")}),
states {esc(", ".join(design.state_names))}. {esc(spec.note)}</p>
<h2>Limits</h2><table>{"".join(limits)}</table>
<h2>LMIs used</h2><table>{lmis}</table>
<p>Maximise log det Q (2.42) with Q = η P⁻¹; V̇ ≤ −αV (2.37).</p>
<h2>Results</h2><table>{"".join(results)}</table>
<h2>Verification</h2><table>{"".join(verif)}</table>
<h2>Gains (u = F x)</h2><table>{gains}</table>
{scen}
<h2>Figures</h2>{figs}
<p>Notes: {esc("; ".join(design.notes) or "none")}</p>
<p><small>Written by TS Studio on {datetime.now(UTC).isoformat(timespec="seconds")}.
Re-run with <code>python reproduce.py</code> or
<code>tsstudio verify-bundle .</code></small></p></body></html>
"""


def _positive(saved: dict, key: str, diffs: list[str]) -> float | None:
    """design.json's ``key`` as a positive finite number, else a listed difference."""
    v = saved.get(key) if isinstance(saved, dict) else None
    if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v < math.inf:
        diffs.append(f"design.json: {key} = {v!r}, not a positive number")
        return None
    return float(v)


def export_bundle(
    out: str | Path,
    design: Any,
    scenario: Any | None = None,
    trace: Any | None = None,
    summary: dict | None = None,
) -> Path:
    """Write a bundle folder for ``design`` (and its scenario run)."""
    from tsstudio.storage.schema import Project, encode_project
    from tsstudio.storage.validate import design_to_json, scenario_to_json, spec_to_json

    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise SpecError(f"--out {str(out)!r}: the folder exists and is not empty")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SpecError(f"--out {str(out)!r}: cannot create: {err.strerror}") from None
    import msgspec

    djson = design_to_json(design)
    obj = spec_to_json(design.spec)
    obj["schema_version"] = 2
    if scenario is not None:
        obj["scenario"] = scenario_to_json(scenario, design.state_names)
    obj["designs"] = [
        {
            "name": "exported",
            "design": djson,
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
        }
    ]
    project = msgspec.convert(obj, Project)
    (out / "project.json").write_bytes(encode_project(project))
    write_json(out / "design.json", djson)
    names = design.state_names
    with open(out / "gains.csv", "w") as fh:
        fh.write("vertex,channel," + ",".join(names) + "\n")
        for j, F in enumerate(design.gains):
            for l, row in enumerate(F):
                fh.write(
                    f"{j + 1},{l + 1}," + ",".join(f"{v:.17g}" for v in row) + "\n"
                )
    arrays = {"F": design.gains, "P": design.P, "eta": np.array(design.eta)}
    if design.H is not None:
        arrays["H"] = design.H
    if design.J is not None:
        arrays["J"] = design.J
    np.savez(out / "gains.npz", **arrays)
    if trace is not None:
        cols = ["t", *names, *[f"u{k + 1}" for k in range(trace.u.shape[1])]]
        data = [trace.t[:, None], trace.x, trace.u]
        if trace.x_t is not None:
            cols += [f"{n}_t" for n in names] + ["c"]
            data += [trace.x_t, trace.c[:, None]]
        np.savetxt(
            out / "trace.csv",
            np.hstack(data),
            delimiter=",",
            header=",".join(cols),
            comments="",
            fmt="%.10g",
        )
    (out / "report.html").write_text(_report(design, summary, _figures(design, trace)))
    (out / "reproduce.py").write_text(REPRODUCE)
    files = sorted(p.name for p in out.iterdir() if p.is_file())
    manifest = {
        "format": "tsstudio-bundle/1",
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "tolerances": TOLERANCES,
        "files": {f: _sha256(out / f) for f in files},
    }
    write_json(out / "manifest.json", manifest)
    return out


def verify_bundle(folder: str | Path, mc_runs: int | None = None) -> list[str]:
    """Differences between a bundle and a fresh run of its project ([] = reproduced)."""
    from tsstudio.storage.schema import decode_project
    from tsstudio.storage.validate import project_to_spec
    from tsstudio.synthesis.design import DesignSpec
    from tsstudio.synthesis.pipeline import synthesize

    folder = Path(folder)
    man_path = folder / "manifest.json"
    if not man_path.is_file():
        raise SpecError(f"bundle {str(folder)!r}: no manifest.json")
    try:
        manifest = json.loads(man_path.read_text())
        files = dict(manifest["files"])
    except (ValueError, KeyError, TypeError):
        raise SpecError(
            f"bundle {str(folder)!r}: manifest.json is not readable"
        ) from None
    diffs: list[str] = []
    # the tolerances and the required files are this code's, never the manifest's
    if manifest.get("tolerances", TOLERANCES) != TOLERANCES:
        diffs.append(
            f"manifest.json: tolerances {manifest.get('tolerances')} differ from "
            f"TS Studio's {TOLERANCES} (the manifest was edited); TS Studio's are used"
        )
    for name in sorted(REQUIRED - set(files)):
        diffs.append(f"{name}: not listed in manifest.json (the manifest was edited)")
    present = {p.name for p in folder.iterdir() if p.is_file()} - {"manifest.json"}
    for name in sorted(present - set(files)):
        diffs.append(f"{name}: in the bundle but not in manifest.json")
    for name, digest in files.items():
        p = (folder / name).resolve()
        if p.parent != folder.resolve():
            raise SpecError(f"bundle manifest names {name!r} outside the bundle")
        if not p.is_file():
            diffs.append(f"{name}: missing")
        elif _sha256(p) != digest:
            diffs.append(f"{name}: changed since export (SHA-256 differs)")
    # an edited bundle is a difference to report, never a crash: what is missing
    # or unreadable is listed and nothing is re-run without it
    for name in ("project.json", "design.json"):
        if not (folder / name).is_file():
            diffs.append(f"{name}: missing, nothing to reproduce")
            return diffs
    project = decode_project(
        (folder / "project.json").read_bytes(), where="bundle project.json"
    )
    spec, _ = project_to_spec(project)
    if not isinstance(spec, DesignSpec):
        raise SpecError(
            "bundle project.json: not a single set-point design; a bundle holds one "
            "(tsstudio export)"
        )
    if mc_runs is not None:
        spec = spec.replace(mc_runs=mc_runs)
    try:
        saved = json.loads((folder / "design.json").read_text())
    except (ValueError, UnicodeDecodeError) as err:
        diffs.append(f"design.json: not JSON ({type(err).__name__}), nothing compared")
        return diffs
    det_q0 = _positive(saved, "det_Q", diffs)
    eta0 = _positive(saved, "eta", diffs)
    try:
        P0 = np.array(saved["P"], dtype=float)
        if P0.ndim != 2 or P0.shape[0] != P0.shape[1] or not np.isfinite(P0).all():
            raise ValueError(f"shape {P0.shape}")
    except (KeyError, TypeError, ValueError) as err:
        diffs.append(f"design.json: P missing or not a finite n x n matrix ({err})")
        P0 = None
    d = synthesize(spec)
    tol = TOLERANCES
    if det_q0 is not None:
        rel = abs(d.det_Q / det_q0 - 1)
        if not rel <= tol["det_Q"]:
            diffs.append(f"det_Q: {d.det_Q:.8g} vs {det_q0:.8g} (rel {rel:.2g})")
    if eta0 is not None and not abs(d.eta - eta0) <= tol["eta"] * max(1.0, eta0):
        diffs.append(f"eta: {d.eta:.8g} vs {eta0:.8g}")
    if P0 is not None and P0.shape != d.P.shape:
        diffs.append(f"P: shape {P0.shape} in design.json, {d.P.shape} now")
    elif P0 is not None:
        relP = np.linalg.norm(d.P - P0) / np.linalg.norm(P0)
        if not relP <= tol["P"]:
            diffs.append(f"P: relative difference {relP:.2g}")
    was = (saved.get("verification") or {}).get("verdict")
    ver = d.verification
    if ver is not None and not ver.ok:
        diffs.append(f"verification: {ver.summary()}")
    elif ver is not None and was is not None and ver.verdict != was:
        diffs.append(f"verdict: {ver.verdict} now, {was} in design.json")
    return diffs
