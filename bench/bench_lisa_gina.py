"""LISA-GINA (Ch. 11) on the Sec. 12.1 pendulum and the Sec. 12.3 VTOL: every number.

Prints, for the pendulum (1.2 m initial cart error, rho = 0.7, 12 V, Q_LQR,2):
alpha_L computed beside the thesis's 1, the settling times of the cart error
(1 % of 1.2 m) and the time c reaches 1 for LISA-GINA and the static 3.6 V
allocation and their ratios (thesis: about 0.5), the peaks of |u|, and the
static allocation without GINA. For the VTOL (e0 = [-50, 0, -20, 0, ...]):
alpha_L beside the thesis's 0.33, the alpha used, the time c reaches 1
(thesis 9.6 s), the maxima of Table 12.3 ([30, 93], [25, 25], [152, 250],
[45, 45]) with their ratios, the run without the governor, and the small
error [-5, 0, -0.5, 0, ...]. Then the thesis's own search for the VTOL's gain
(Sec. 12.3: one linear gain designed with the over-saturating DA,
``vtol_scenario(gains="linear")``) at alpha = 0.66 (the thesis's 2 alpha_L),
0.8, 1.0 and 2 alpha_L computed: the gain's largest entry, V(e0)/eta0, the time
c reaches 1, the unsaturated demands against Table 12.3 and the run without
the governor. Wall times of each run (the machine may be busy: compare ratios
within one run).

    python bench/bench_lisa_gina.py [--only pendulum|vtol|vtol-linear]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tsstudio.errors import TSStudioError
from tsstudio.tracking.lisa_gina import (
    TABLE_12_3,
    pendulum_scenario,
    settling_time,
    vtol_scenario,
)


def _fmt(a: np.ndarray) -> str:
    return "[" + ", ".join(f"{float(v):.4g}" for v in np.atleast_1d(a)) + "]"


def pendulum() -> None:
    t0 = time.perf_counter()
    sc = pendulum_scenario()
    print(
        f"pendulum: built in {time.perf_counter() - t0:.2f} s; " + "; ".join(sc.notes)
    )
    print(
        f"  alpha_L computed {sc.alpha_L:.4f} (thesis-reported {sc.alpha_L_thesis}); "
        f"alpha of the DA {sc.da.alpha:.4f}"
    )
    out = {}
    for sign in (1.0, -1.0):
        for alloc in ("lisa", "static"):
            t0 = time.perf_counter()
            tr = sc.run(alloc, e0=np.array([0.0, sign * 1.2, 0.0, 0.0]))
            wall = time.perf_counter() - t0
            ts = settling_time(tr.t, tr.e[:, 1], 0.012)
            out[(sign, alloc)] = (ts, tr.c_one_time())
            print(
                f"  e0_x = {sign * 1.2:+.1f} m {alloc:6s}: settle(1 %) {ts:.3f} s, "
                f"c = 1 at {tr.c_one_time():.3f} s, max|u| {_fmt(tr.peaks['u'])} V, "
                f"max|u_e| {_fmt(tr.peaks['u_e'])} V, demand "
                f"{_fmt(tr.peaks['u_e_demand'])} V, failure {tr.failure!r} "
                f"({wall:.2f} s wall)"
            )
        (a, ca), (b, cb) = out[(sign, "lisa")], out[(sign, "static")]
        print(
            f"  ratio LISA-GINA / static: settle {a / b:.3f}, c = 1 {ca / cb:.3f} "
            "(thesis: about 0.5)"
        )
    tr = sc.run("static", governor=False, t_end=6.0)
    print(
        f"  static without GINA: {tr.failure or 'no failure'}; demand "
        f"{_fmt(tr.peaks['u_e_demand'])} V (thesis: unstable, > 30 V)"
    )


def printed_gain_decay(times: int = 401) -> None:
    """(12.21) on the nonlinear loop, independently of the error model: the
    spectral abscissa of the closed loop's finite-difference Jacobian at the
    trajectory (V' <= -alpha V needs alpha <= -2 max Re lambda), and the LO
    model's reflection symmetry (x, theta, u2) -> -(x, theta, u2), i <-> r-1-i."""
    from tsstudio.plants.vtol import VtolParams, augmented_field
    from tsstudio.tracking.error import VTOL_F_12_21, vtol_error_model
    from tsstudio.tracking.vtol import evaluate, evasive_trajectory

    p, traj = VtolParams(), evasive_trajectory()
    F = np.asarray(VTOL_F_12_21, dtype=float)
    ts = np.linspace(0.0, traj.t_e, times)
    out = evaluate(traj.coefficients, traj.t_e, ts, p)
    xT = np.concatenate([out["x"], out["u"]]).T[:, None, :]  # (times, 1, 8)
    vT = out["v"].T[:, None, :]
    d = 1e-6 * np.eye(8)  # one perturbed state per column: (8, 8)
    dv = d @ F.T  # v = v_T + F (x_T - x): the perturbation's input, (8, 2)
    up = augmented_field(xT + d, vT - dv, p)  # (times, 8 columns, 8)
    dn = augmented_field(xT - d, vT + dv, p)
    J = np.swapaxes((up - dn) / 2e-6, 1, 2)  # J[k, :, j] = d field / d x_j
    absc = np.max(np.linalg.eigvals(J).real, axis=1)
    k = int(np.argmax(absc))
    print(
        f"  (12.21) on the nonlinear loop, {times} times: spectral abscissa "
        f"{absc[0]:.4f} at hover (t = 0), worst {absc[k]:.4f} at t = {ts[k]:.3f} s: "
        f"V' <= -alpha V at most for alpha < {-2 * absc[k]:.4f} (thesis: 0.66)"
    )
    em = vtol_error_model(traj, 11)
    g = np.array([-1.0, -1, 1, 1, -1, -1])
    A, B = np.asarray(em.A), np.asarray(em.B_plant)
    res = max(
        max(
            float(np.max(np.abs(A[-1 - i] - g[:, None] * A[i] * g[None, :]))),
            float(np.max(np.abs(B[-1 - i] - g[:, None] * B[i] * [1.0, -1.0]))),
        )
        for i in range(A.shape[0])
    )
    gap = float(np.max(np.abs(F - F * np.r_[g, 1.0, -1.0] * [[1.0], [-1.0]])))
    print(
        f"  the LO model's reflection residual {res:.2g}; (12.21)'s distance from "
        f"a reflection-invariant gain max|F - R_u F R| {gap:.4g}"
    )


def vtol() -> None:
    t0 = time.perf_counter()
    sc = vtol_scenario()
    print(f"vtol: built in {time.perf_counter() - t0:.2f} s")
    for n in sc.notes:
        print("  " + n)
    printed_gain_decay()
    print(
        f"  alpha_L computed {sc.alpha_L:.4f} (thesis-reported {sc.alpha_L_thesis}); "
        f"alpha of the DA {sc.da.alpha:.4f}; V(e0)/eta0(0) = "
        f"{float(sc.e0 @ sc.da.P @ sc.e0) / float(sc.eta_t[0]):.3f}"
    )
    table = TABLE_12_3
    for gov in (True, False):
        t0 = time.perf_counter()
        tr = sc.run("lisa", governor=gov)
        wall = time.perf_counter() - t0
        c1 = tr.c_one_time() if gov else float("nan")
        print(
            f"  governor {gov}: c = 1 at {c1:.3f} s "
            "(thesis 9.6 s), "
            f"failure {tr.failure!r}, final |e_x|, |e_y| "
            f"{_fmt(np.abs(tr.e[-1, [0, 2]]))} m, max|theta| "
            f"{float(np.max(np.abs(tr.x[:, 4]))):.3f} rad, inside the DA at t0 "
            f"{bool(tr.inside[0])} ({wall:.2f} s wall)"
        )
        for key, (name, thesis) in table.items():
            v = tr.peaks[key]
            print(
                f"    {name:20s} {_fmt(v)} vs Table 12.3 {_fmt(thesis)}: ratio "
                f"{_fmt(v / np.array(thesis))}"
            )
        print(
            f"    applied |v| {_fmt(tr.peaks['u'])}, actuator |u| "
            f"{_fmt(tr.peaks['u_state'])}"
        )
    e0 = np.array([-5.0, 0, -0.5, 0, 0, 0, 0, 0])
    tr = sc.run("lisa", e0=e0, t_end=14.0)
    d = np.hypot(tr.e[:, 0], tr.e[:, 2])
    marks = ", ".join(
        f"{p:g} % at {settling_time(tr.t, d, p / 100 * d[0]):.2f} s" for p in (5, 1)
    )
    print(
        f"  small error: c = 1 at {tr.c_one_time():.3f} s, position error {marks} "
        f"(t_e = 10 s), |e| at 10 s {float(np.interp(10.0, tr.t, d)):.3f} m, "
        f"saturated |v_e| {_fmt(tr.peaks['u_e'])}"
    )


def vtol_linear(alphas: tuple[float, ...] = (0.66, 0.8, 1.0)) -> None:
    """Sec. 12.3's search: one linear gain with the DA, at several decay rates."""
    sc0 = vtol_scenario()
    for alpha in (*alphas, 2.0 * sc0.alpha_L):
        t0 = time.perf_counter()
        try:
            sc = vtol_scenario(alpha=alpha, gains="linear")
        except TSStudioError as err:
            print(f"vtol linear alpha {alpha:.4g}: {type(err).__name__}: {err}")
            continue
        built = time.perf_counter() - t0
        print(
            f"vtol linear alpha {alpha:.4g}: built in {built:.2f} s, verdict "
            f"{sc.da.verdict} (LO model), max|F| {float(np.max(np.abs(sc.F))):.4g}, "
            f"V(e0)/eta0(0) {float(sc.e0 @ sc.da.P @ sc.e0) / float(sc.eta_t[0]):.4g}"
        )
        for gov in (True, False):
            tr = sc.run("lisa", governor=gov)
            until, worst = tr.outside_da()
            print(
                f"  governor {gov}: c = 1 at "
                f"{tr.c_one_time() if gov else float('nan'):.3f} s (thesis 9.6 s), "
                f"failure {tr.failure or 'none'!r}, max|theta| "
                f"{float(np.max(np.abs(tr.x[:, 4]))):.3f} rad, outside the DA "
                f"until {until:.3f} s (max V/eta {worst:.3g}), demand amplitude "
                f"{_fmt(tr.peaks['u_e_demand'])} rate {_fmt(tr.peaks['rate_demand'])}"
                " (Table 12.3 [30, 93], [152, 250])"
            )


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("pendulum", "vtol", "vtol-linear"))
    only = ap.parse_args().only
    for name, run in (
        ("pendulum", pendulum),
        ("vtol", vtol),
        ("vtol-linear", vtol_linear),
    ):
        if only in (None, name):
            run()
