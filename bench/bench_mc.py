"""Monte-Carlo throughput: 1e4 pendulum trajectories of 10 s from the exp-1 DA.

Prints, in one run, the wall time of each integration path and its ratios
(issue 10: 1e4 continuous-time runs of 10 s in <= 2 s on 2 cores):

* exact-actuator, the continuous loop (command evaluated continuously, not
  held) with the actuator (3.10) and the plant's linear part integrated
  exactly (``simulate_batch(method="exact-actuator")``), observed at the
  plant's step: as the verification runs it (``span=MC_SPAN`` steps per
  integration step, the error in P's norm) on the two cores (forked workers)
  and on one, and with span 1 (one step per observation) on one;
  its ratio to the goal, to the 70.7 s quoted in issue 10 and to continuous
  RK4 at the stability step (1 ms, tau = 1000 1/s) measured here on 1e3 runs
  and scaled to 1e4;
* sampled, dt = 10 ms: command held per step (the digital loop, a different
  loop);
* the verification's own Monte-Carlo (``verify.monte_carlo``, its claims
  observed every 10 ms) on the same runs: on forked processes, and on a
  LocalCluster of 2 workers (the studio's path);
* ``synthesize(get_preset("pendulum/exp-1").spec)`` wall to wall (its 1000
  Monte-Carlo runs included).

    python bench/bench_mc.py [--quick]     (--quick: 1e3 runs instead of 1e4)
    python bench/bench_mc.py --accuracy    (only: V along 64 runs vs LSODA)
    python bench/bench_mc.py --profile [--quick]   (only: where the time goes)

``--accuracy`` prints max_t |V(x(t)) - V_LSODA(t)| / V(0) of the exact-actuator
path along 64 runs of 10 s from the DA boundary (4 seeds x 10 random starts and
the 6 with the largest |F x|), LSODA at rtol 1e-10, atol 1e-12, at every 10 ms
observation, for the verification's setting (``MC_SPAN`` steps of 10 ms per
integration step, the error in P's norm) and for the default (span 1).

``--profile`` integrates the batch on one process with a counting integrator,
as the verification runs it, and prints, per refinement level (0 = the
integration step h = MC_SPAN plant steps, k = h / 4^k), the number of ``step``
groups (numpy batches), the rows in them, their CPU time, how many rows asked
for a redo, and the CPU time of the field evaluations (controller command,
actuator, plant) inside them; then the CPU time after 0.16, 0.48, 0.96, 2.08,
5.12 and 9.92 s of simulated time.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from scipy.integrate import solve_ivp

from tsstudio.ellipsoid import boundary_samples, interior_samples, level_values
from tsstudio.presets import get_preset
from tsstudio.sim import integrate
from tsstudio.sim.integrate import plant_step, simulate_batch, stable_step
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import build_loop, solve_da
from tsstudio.synthesis.verify import MC_SPAN, monte_carlo

warnings.filterwarnings("ignore")
GOAL_S = 2.0
TODAY_S = 70.7
"""1e4 continuous RK4 runs at 1 ms before the exact-actuator path (issue 10)."""


def accuracy(loop, P: np.ndarray, dt: float, t_end: float = 10.0) -> None:  # noqa: ANN001
    """Max V error relative to V(0) against LSODA, per seed (see the module doc),
    at every observation step dt: for the verification's setting (span
    ``MC_SPAN``, the error in P's norm) and for the default (span 1)."""
    for label, kw in (
        ("verification (span, P norm)", {"weight": P, "span": MC_SPAN}),
        ("default (span 1)", {}),
    ):
        print(f"{label}:")
        _accuracy(loop, P, dt, t_end, kw)


def _accuracy(loop, P: np.ndarray, dt: float, t_end: float, kw: dict) -> None:  # noqa: ANN001
    steps = int(round(t_end / dt))
    t = np.arange(steps + 1) * dt
    worst = 0.0
    for seed in (5, 7, 11, 13):
        x = boundary_samples(P, 1.0, 400, np.random.default_rng(seed))
        x = x[loop.reachable(x)]
        strong = np.argsort(-np.abs(loop.command(x)[:, 0]))[:6]
        x0 = np.concatenate([x[:10], x[strong]])
        seen: list[np.ndarray] = []
        simulate_batch(
            loop,
            x0,
            t_end,
            dt,
            method="exact-actuator",
            observe=lambda _t, xx, _f, seen=seen: seen.append(xx.copy()) and False,
            **kw,
        )
        V = np.array([level_values(P, y) for y in seen])
        errs = []
        for i in range(len(x0)):
            ref = solve_ivp(
                lambda _t, z: loop.rhs(z[None])[0],
                (0.0, t[-1]),
                x0[i],
                method="LSODA",
                t_eval=t,
                rtol=1e-10,
                atol=1e-12,
            ).y.T
            Vr = level_values(P, ref)
            errs.append(float(np.max(np.abs(V[:, i] - Vr)) / Vr[0]))
        worst = max(worst, max(errs))
        print(
            f"seed {seed}: 16 runs of {t_end:g} s, max |V - V_LSODA| / V(0) = "
            f"{max(errs):.2e}"
        )
    print(f"all 64 runs: {worst:.2e} (test and MC allowance 1e-6)")


def profile(
    loop, P: np.ndarray, x0: np.ndarray, dt: float, t_end: float = 10.0
) -> None:  # noqa: ANN001
    """Where the exact-actuator path spends its time, as the verification runs
    it (steps of ``MC_SPAN`` observation steps, the error in P's norm; see the
    module doc)."""
    stats: dict[int, list[float]] = {}
    field_cpu = [0.0]
    calls = [0]

    class Counting(integrate._ExactActuator):
        def field(self, y, w):  # noqa: ANN001, ANN202
            c0 = time.process_time()
            out = super().field(y, w)
            field_cpu[0] += time.process_time() - c0
            return out

        def _group(self, y, f0, c0, w, plan, dense=0):  # noqa: ANN001, ANN202, PLR0913
            t0, f_before = time.process_time(), field_cpu[0]
            out = super()._group(y, f0, c0, w, plan, dense)
            cpu, fcpu = time.process_time() - t0, field_cpu[0] - f_before
            calls[0] += 1
            for s_, e_, _, h_ in plan:  # the call's time shared by its rows
                level = int(round(np.log(self.dt / h_) / np.log(self.sub)))
                s = stats.setdefault(level, [0, 0, 0.0, 0, 0.0])
                share = (e_ - s_) / len(y)
                s[0] += 1
                s[1] += e_ - s_
                s[2] += cpu * share
                s[3] += int(np.count_nonzero(out[3][s_:e_]))  # a redo code
                s[4] += fcpu * share
            return out

    h = dt * MC_SPAN
    ea = Counting(loop, h, None, depth=integrate.span_depth(MC_SPAN), weight=P)
    x = np.array(x0, dtype=float)
    steps = int(round(t_end / h))
    marks = {int(round(t / h)): t for t in (0.16, 0.48, 0.96, 2.08, 5.12, 9.92)}
    with (
        np.errstate(over="ignore", invalid="ignore"),
        integrate.threadpool_limits(1, "blas"),
    ):
        c0 = time.process_time()
        f, c = ea.field(x, None)
        seen = []
        for k in range(1, steps + 1):
            x, f, c, _ = ea.advance(x, f, c, None, marks=MC_SPAN)
            if k in marks:
                seen.append(f"{marks[k]:g} s: {time.process_time() - c0:6.2f}")
    total = time.process_time() - c0
    print(f"exact-actuator profile, {len(x0)} runs x {t_end:g} s, one process:")
    print(f"  CPU after simulated time: {', '.join(seen)} s")
    print(
        "  level  h          groups      rows  rows/grp  redo rows   CPU s  of it field"
        "  (a call's CPU shared by its groups' rows)"
    )
    for lv in sorted(stats):
        g, rows, cpu, redo, fcpu = stats[lv]
        print(
            f"  {lv:>5}  h/{ea.sub**lv:<7} {int(g):>7} {int(rows):>9} "
            f"{rows / g:>9.0f} {int(redo):>10} {cpu:7.2f}  {fcpu:7.2f}"
        )
    sub_cpu = sum(v[2] for lv, v in stats.items() if lv > 0)
    print(
        f"  total {total:.2f} s CPU: step groups {stats[0][2]:.2f} s, sub-step "
        f"groups {sub_cpu:.2f} s ({calls[0]} step calls), field evaluations "
        f"{field_cpu[0]:.2f} s, "
        f"the rest (indexing, bookkeeping) "
        f"{total - stats[0][2] - sub_cpu:.2f} s"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="1e3 runs instead of 1e4")
    ap.add_argument("--accuracy", action="store_true", help="only V vs LSODA")
    ap.add_argument("--profile", action="store_true", help="only: where the time goes")
    args = ap.parse_args()
    runs = 1000 if args.quick else 10_000
    scale = 10_000 / runs
    spec = get_preset("pendulum/exp-1").spec
    syn = solve_da(spec)
    loop = build_loop(syn, spec)
    P = np.linalg.inv(syn.sol.Q)
    rng = np.random.default_rng(0)
    x = interior_samples(P, 1.0, 40_000, rng)
    x0 = x[np.abs(x[:, 4]) <= 16.0][:runs]
    dt_rk4 = stable_step(loop, syn.model.A, syn.model.B)
    dt_ex = plant_step(loop, syn.model.A, syn.model.B)
    if args.accuracy:
        accuracy(loop, P, dt_ex)
        return
    if args.profile:
        profile(loop, P, x0, dt_ex)
        return

    cpu_of: dict[str, float] = {}

    def run(label: str, x0, dt: float, method: str, workers: int = 1, **kw) -> float:  # noqa: ANN003
        t0, c0 = time.perf_counter(), time.process_time()
        xf = simulate_batch(loop, x0, 10.0, dt, method=method, workers=workers, **kw)
        s, cpu = time.perf_counter() - t0, time.process_time() - c0
        vmax = float(np.max(level_values(P, xf)))
        cpu_of[label] = cpu / len(x0) * 1000
        # this process's CPU time: on a shared machine wall/cpu > 1 shows the
        # run waited for the cores (with forked workers it counts the first part)
        print(
            f"{label:<44} N={len(x0):>6} dt={dt:<7.3g} {s:8.2f} s  "
            f"(cpu here {cpu:6.2f} s)  max V(10 s) = {vmax:.1e}"
        )
        return s

    print(f"goal: 1e4 continuous-time trajectories x 10 s in <= {GOAL_S} s, 2 cores")
    mc = {"weight": P, "span": MC_SPAN}  # what the verification runs
    e2 = run("exact-actuator MC, 2 processes", x0, dt_ex, "exact-actuator", 2, **mc)
    e1 = run("exact-actuator MC, 1 process", x0, dt_ex, "exact-actuator", **mc)
    d1 = run("exact-actuator span 1, 1 process", x0, dt_ex, "exact-actuator")
    e2, e1, d1 = e2 * scale, e1 * scale, d1 * scale
    r1 = run("continuous RK4 at 1 ms, 1 process", x0[:1000], dt_rk4, "rk4") * 10
    s2 = run("sampled (held command), 2 processes", x0, 0.01, "sampled", 2) * scale
    s1 = run("sampled (held command), 1 process", x0, 0.01, "sampled") * scale
    print(f"\nper 1e4 runs of 10 s{' (scaled from 1e3)' if args.quick else ''}:")
    for label, s in (
        ("exact-actuator MC (span, P norm), 2 processes", e2),
        ("exact-actuator MC (span, P norm), 1 process", e1),
        ("exact-actuator span 1, largest entry, 1 process", d1),
        ("continuous RK4 1 ms, 1 process (1e3 x 10)", r1),
        ("sampled, 2 processes", s2),
        ("sampled, 1 process", s1),
    ):
        print(f"  {label:<50} {s:8.2f} s  ratio to goal {s / GOAL_S:5.2f}")
    print(
        f"  exact-actuator 2 processes: {TODAY_S / e2:5.1f}x faster than the quoted "
        f"{TODAY_S} s, {r1 / e2:5.1f}x faster than RK4 measured here "
        f"(1 process vs 1 process: {r1 / e1:5.1f}x); span {MC_SPAN} with P's norm vs "
        f"span 1 with the largest entry, 1 process: {d1 / e1:4.2f}x"
    )
    one = cpu_of["exact-actuator MC, 1 process"]
    print(
        f"  exact-actuator CPU per 1e3 runs of 10 s, 1 process: {one:5.2f} s "
        f"(goal ~0.4 s = 1e4 in {GOAL_S} s on 2 cores: ratio {one / 0.4:5.2f})"
    )
    # the verification's own Monte-Carlo: the same runs with its claims (V never
    # increases, the decay inside the LMI level) observed every 10 ms
    def verification_mc(n: int, t_end: float, seed: int) -> tuple[float, int]:
        t0 = time.perf_counter()
        counts, _ = monte_carlo(
            loop, P, 1.0, n, t_end, syn.model.A, syn.model.B,
            np.random.default_rng(seed), eta0=1.0, alpha=spec.alpha,
        )
        return (time.perf_counter() - t0) * scale, counts["violations"]

    # on forked processes, then on the studio's path (and the CLI's with
    # --scheduler local, its sweeps by default): a LocalCluster of two worker
    # processes, started and warmed first (not timed)
    from tsstudio import cluster

    for label, local in (
        ("2 processes", False),
        ("a LocalCluster of 2 workers (the studio's path)", True),
    ):
        client = cluster.connect(n_workers=2) if local else None
        try:
            with cluster.use(client):
                if client is not None:
                    verification_mc(200, 1.0, 1)  # the workers' imports
                s, violations = verification_mc(runs, 10.0, 0)
        finally:
            if client is not None:
                cluster.close(client)
        print(
            f"  verify.monte_carlo ({runs} runs of 10 s, the claims observed every "
            f"10 ms, {label}): {s:5.2f} s per 1e4  ratio to goal "
            f"{s / GOAL_S:5.2f}; {violations} violations"
        )
    t0 = time.perf_counter()
    design = synthesize(spec)
    s = time.perf_counter() - t0
    ver = design.verification
    print(
        f"\nsynthesize(pendulum/exp-1): {s:6.2f} s wall (goal well under 2 s: ratio "
        f"{s / GOAL_S:4.2f}); verdict {ver.verdict}, {ver.mc_runs} MC runs, "
        f"{ver.mc_violations} violations"
    )


if __name__ == "__main__":
    main()
