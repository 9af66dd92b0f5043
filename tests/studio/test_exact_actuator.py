"""The exact-actuator integrator of the continuous loop agrees with LSODA on V."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tsstudio.ellipsoid import boundary_samples, level_values
from tsstudio.presets import get_preset
from tsstudio.sim import integrate
from tsstudio.sim.integrate import (
    _ExactActuator,
    plant_step,
    simulate_batch,
    stable_step,
)
from tsstudio.synthesis.solve import build_loop, solve_da

T_END = 2.0


@pytest.fixture(scope="module")
def exp1():
    spec = get_preset("pendulum/exp-1").spec
    syn = solve_da(spec)
    loop = build_loop(syn, spec)
    P = np.linalg.inv(syn.sol.Q)  # the DA X(P, 1) of the design
    rng = np.random.default_rng(3)
    x = boundary_samples(P, 1.0, 200, rng)
    x = x[loop.reachable(x)]  # on the DA boundary, |u| <= u_max
    strong = np.argsort(-np.abs(loop.command(x)[:, 0]))[:3]  # saturating starts
    x0 = np.concatenate([x[:4], x[strong]])
    dt = plant_step(loop, syn.model.A, syn.model.B)
    steps = int(round(T_END / dt))
    t = np.arange(steps + 1) * dt
    ref = np.stack(
        [
            solve_ivp(
                lambda _, z: loop.rhs(z[None])[0],
                (0.0, t[-1]),
                x0[i],
                method="LSODA",
                t_eval=t,
                rtol=1e-10,
                atol=1e-12,
            ).y.T
            for i in range(len(x0))
        ],
        axis=1,
    )  # (steps + 1, runs, 5)
    return syn, loop, P, x0, dt, t, ref


def _trajectory(loop, x0, dt, t_end, **kw):
    ea = _ExactActuator(loop, dt, None, **kw)
    x = x0.copy()
    f, c = ea.field(x, None)
    out = [x]
    for _ in range(int(round(t_end / dt))):
        x, f, c, _ = ea.advance(x, f, c, None)
        out.append(x)
    return np.array(out)


def _v_error(P, traj, ref):
    """max_t |V(t) - V_LSODA(t)| / V(0) per run (V(0) = 1: the DA boundary)."""
    V = np.array([level_values(P, y) for y in traj])
    Vr = np.array([level_values(P, y) for y in ref])
    return np.max(np.abs(V - Vr), axis=0) / Vr[0]


def test_the_step_is_the_plants_not_taus(exp1):
    syn, loop, *_ = exp1
    assert stable_step(loop, syn.model.A, syn.model.B) == pytest.approx(1e-3, rel=1e-3)
    # friction pole -142 1/s: 1.5 / 142 > 10 ms, capped at 10 ms
    assert plant_step(loop, syn.model.A, syn.model.B) == pytest.approx(0.01)


def test_runs_exercise_saturation_and_rate_limit(exp1):
    _, loop, _, x0, _, _, ref = exp1
    v = np.array([loop.command(y) for y in ref])[..., 0]  # (steps, runs)
    u = ref[..., 4]
    rate = loop.tau[0] * (np.clip(v, -16.0, 16.0) - u)
    assert np.sum(np.any(np.abs(v) > 16.0, axis=0)) >= 3  # amplitude saturates
    assert np.sum(np.abs(rate[0]) > 1000.0) >= 4  # rate-limited starts
    assert level_values(exp1[2], x0) == pytest.approx(np.ones(len(x0)))


def test_agrees_with_lsoda_on_v_within_1e_6(exp1):
    _, loop, P, x0, dt, _, ref = exp1
    err = _v_error(P, _trajectory(loop, x0, dt, T_END), ref)
    assert np.all(err < 1e-6), err
    assert dt == pytest.approx(0.01)  # at the plant's step, ten times RK4's


def test_kink_sub_steps_are_what_makes_it_accurate(exp1):
    _, loop, P, x0, dt, _, ref = exp1
    plain = _v_error(P, _trajectory(loop, x0, dt, T_END, depth=0), ref)
    assert np.max(plain) > 1e-6  # without sub-steps the kinks and the start cost
    assert np.max(_v_error(P, _trajectory(loop, x0, dt, T_END), ref)) < np.max(plain)


def test_batch_observe_and_workers(exp1):
    _, loop, P, x0, dt, t, ref = exp1
    seen = []
    end = simulate_batch(
        loop,
        x0,
        T_END,
        dt,
        method="exact-actuator",
        observe=lambda tt, x, xd: seen.append((tt, x.copy(), xd.copy())) and False,
    )
    assert [s[0] for s in seen] == pytest.approx(list(t))
    assert seen[-1][1] == pytest.approx(end)
    # the observed x_hat' is the loop's own right-hand side
    assert seen[3][2] == pytest.approx(loop.rhs(seen[3][1]), rel=1e-12, abs=1e-12)
    two = simulate_batch(loop, x0, T_END, dt, method="exact-actuator", workers=2)
    assert two == pytest.approx(end, rel=1e-10, abs=1e-12)  # same rows, other blocks
    assert level_values(P, end) == pytest.approx(level_values(P, ref[-1]), abs=1e-6)


def _observed(loop, x0, dt, t_end, w=None, **kw):
    """States and times ``simulate_batch`` hands to ``observe`` (exact-actuator)."""
    seen, ts, xdots = [], [], []

    def observe(t, x, xd):
        ts.append(t)
        seen.append(x.copy())
        xdots.append(xd)
        return False

    simulate_batch(
        loop, x0, t_end, dt, w=w, method="exact-actuator", observe=observe, **kw
    )
    return np.array(ts), np.array(seen), xdots


class _Rows(dict):
    """Rows of field evaluations per ``key`` (the one counted now)."""

    key = ""


def _count_field_rows(monkeypatch) -> _Rows:
    """Count the rows ``_ExactActuator.field`` evaluates, under ``calls.key``."""
    calls = _Rows()

    def field(self, y, w, _orig=_ExactActuator.field):
        calls[calls.key] = calls.get(calls.key, 0) + len(y)
        return _orig(self, y, w)

    monkeypatch.setattr(_ExactActuator, "field", field)
    return calls


def test_the_verifications_setting_agrees_with_lsoda_at_every_step(exp1, monkeypatch):
    """span 4 (steps of 40 ms, the states in between by the continuous extension
    or the sub-steps) and the error measured in P's norm, as ``monte_carlo``
    runs it: V within 1e-6 of V(0) of LSODA at every 10 ms observation, also
    inside the steps; fewer field evaluations than the default."""
    _, loop, P, x0, dt, t, ref = exp1
    ts, got, xdots = _observed(loop, x0, dt, T_END, weight=P, span=4)
    assert ts == pytest.approx(t)  # observed at every plant step, not every 4th
    assert [xd is None for xd in xdots[:5]] == [False, True, True, True, False]
    err = _v_error(P, got, ref)
    assert np.all(err < 1e-6), err
    # the observations inside a step: the states between are not the step's ends
    assert not np.allclose(got[1], got[0]) and not np.allclose(got[1], got[4])

    calls = _count_field_rows(monkeypatch)
    for key, kw in (("default", {}), ("span", {"weight": P, "span": 4})):
        calls.key = key
        simulate_batch(loop, x0, T_END, dt, method="exact-actuator", **kw)
    assert calls["span"] < 0.6 * calls["default"], calls


def test_richardson_groups_keep_the_accuracy_with_fewer_evaluations(
    exp1, monkeypatch
):
    """The verification's own setting (span 16, P's norm): the sub-steps that
    redo a step rejected for its error estimate alone are kept when they end
    within RICHARDSON x etol of it. V stays within 1e-6 of V(0) of LSODA at every
    10 ms observation with the groups; every group sent back (RICHARDSON = 0)
    gives the states of no groups at all (None) up to round-off, so the way back
    to a group's start leaves nothing of the discarded sub-steps; and the groups
    need fewer field evaluations than no groups."""
    _, loop, P, x0, dt, t, ref = exp1
    calls = _count_field_rows(monkeypatch)
    states = {}
    for key, factor in (
        ("groups", integrate.RICHARDSON),
        ("back", 0.0),
        ("none", None),
    ):
        calls.key = key
        monkeypatch.setattr(integrate, "RICHARDSON", factor)
        ts, got, _ = _observed(loop, x0, dt, T_END, weight=P, span=16)
        assert ts == pytest.approx(t)
        err = _v_error(P, got, ref)
        assert np.all(err < 1e-6), (key, err)
        states[key] = got
    scale = np.max(np.abs(states["none"]))
    assert np.max(np.abs(states["back"] - states["none"])) <= 1e-11 * scale
    assert calls["groups"] < 0.95 * calls["none"] < calls["back"], calls


def test_a_long_step_that_blows_up_is_redone_not_kept(exp1):
    """Starts 30x the DA boundary (review: at span 16 one 160 ms step across the
    rate-limited ramp reached |y| = 2.5e8 and was kept as "diverged" while its
    sub-steps stay bounded): every run stays as bounded as at span 1."""
    syn, loop, P, _, dt, _, _ = exp1
    x = boundary_samples(P, 1.0, 1200, np.random.default_rng(3))
    X = 30 * x[loop.reachable(x)][:60]
    one = simulate_batch(loop, X, 2.0, dt, method="exact-actuator")
    sixteen = simulate_batch(
        loop, X, 2.0, dt, method="exact-actuator", weight=P, span=16
    )
    assert np.all(np.isfinite(sixteen))
    big = np.max(np.abs(one), axis=1)
    assert np.max(np.abs(sixteen), axis=1) == pytest.approx(big, rel=0.05, abs=1.0)


def test_span_and_weight_are_checked(exp1):
    _, loop, P, x0, dt, _, _ = exp1
    with pytest.raises(ValueError, match="span = 3"):
        simulate_batch(loop, x0, 0.1, dt, method="exact-actuator", span=3)
    with pytest.raises(ValueError, match="weight: shape"):
        simulate_batch(loop, x0, 0.1, dt, method="exact-actuator", weight=P[:4, :4])
    with pytest.raises(ValueError, match="positive definite"):
        simulate_batch(loop, x0, 0.1, dt, method="exact-actuator", weight=-P)


def test_a_span_that_does_not_divide_the_run_ends_on_time(exp1):
    """t_end = 0.25 s: six steps of 40 ms, then one of 10 ms; the last state
    agrees with the default path's."""
    _, loop, P, x0, dt, _, _ = exp1
    ts, got, _ = _observed(loop, x0, dt, 0.25, weight=P, span=4)
    assert ts == pytest.approx(np.arange(26) * dt)
    plain = simulate_batch(loop, x0, 0.25, dt, method="exact-actuator")
    assert level_values(P, got[-1]) == pytest.approx(level_values(P, plain), abs=1e-6)


@pytest.mark.parametrize("span", [1, 4])
def test_a_two_input_vertex_loop_with_actuator_feedback(span):
    # m = 2 channels (modes combine per channel), gains on the actuator states
    # (F_u != 0), a vertex plant blended by per-run weights w; span 4 with the
    # error in the norm of V = |x|^2 (weight I)
    from tsstudio.sim.loop import ClosedLoop, random_weights

    A = np.array(
        [
            [[0.0, 1.0, 0.0], [-2.0, -3.0, 1.0], [0.0, 0.0, -40.0]],
            [[0.0, 1.0, 0.0], [-1.0, -2.0, 0.5], [0.5, 0.0, -60.0]],
        ]
    )
    B = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 20.0]]] * 2)
    F = np.array(
        [
            [[-3.0, -1.0, 0.0, 0.1, 0.0], [0.0, 0.0, -2.0, 0.0, -0.2]],
            [[-4.0, -1.5, 0.0, 0.0, 0.0], [0.2, 0.0, -3.0, 0.0, 0.1]],
        ]
    )
    loop = ClosedLoop.for_vertices(
        A, B, F, np.array([1.0, 2.0]), np.array([300.0, 800.0]), np.array([40.0, 90.0])
    )
    rng = np.random.default_rng(0)
    x0 = np.hstack([rng.uniform(-1.5, 1.5, (6, 3)), rng.uniform(-1.0, 1.0, (6, 2))])
    w = random_weights(2, 6, rng)
    dt = plant_step(loop, A, B)
    assert dt == pytest.approx(min(0.01, 1.5 / 60.0))
    kw = {} if span == 1 else {"span": span, "weight": np.eye(5)}
    t, seen, _ = _observed(loop, x0, dt, 1.0, w=w, **kw)
    assert t == pytest.approx(np.arange(len(seen)) * dt)
    for i in range(len(x0)):
        ref = solve_ivp(
            lambda _, z, i=i: loop.rhs(z[None], w[i : i + 1])[0],
            (0.0, t[-1]),
            x0[i],
            method="LSODA",
            t_eval=t,
            rtol=1e-10,
            atol=1e-12,
        ).y.T
        got = np.array([s[i] for s in seen])
        V, Vr = np.sum(got**2, axis=1), np.sum(ref**2, axis=1)
        assert np.max(np.abs(V - Vr)) / Vr[0] < 1e-6


def _group_reference(ea, y, f0, c0, h, kinds):
    """The ETDRK4 step written out stage by stage (one matmul per coefficient)."""
    C = ea.coeffs(kinds, h)
    LT = C["LT"]

    def rem(z):
        return ea.field(z, None)[0] - z @ LT

    N0 = f0 - y @ LT
    Na = rem(y @ C["E2"] + N0 @ C["a21"])
    Nb = rem(y @ C["E2"] + N0 @ C["a31"] + Na @ C["a32"])
    Nc = rem(y @ C["E"] + N0 @ C["a41"] + (Na + Nb) @ C["a42"])
    Nab = Na + Nb
    Nd = rem(y @ C["E2"] + N0 @ C["a51"] + Nab @ C["a52"] + Nc @ C["a54"])
    return y @ C["E"] + N0 @ C["b1"] + Nc @ C["b4"] + Nd @ C["b5"]


def test_field_is_the_loop_rhs_and_its_mode_classes(exp1):
    _, loop, _, x0, dt, _, ref = exp1
    ea = _ExactActuator(loop, dt, None)
    y = ref.reshape(-1, ref.shape[2])  # every LSODA state of the 7 runs
    f, c = ea.field(y, None)
    assert np.array_equal(f, loop.rhs(y))
    v = loop.command(y)[:, 0]
    d = loop.tau[0] * (np.clip(v, -16.0, 16.0) - y[:, 4])
    amp = np.sign(v) * (np.abs(v) > 16.0)
    want = np.where(np.abs(d) > 1000.0, 3 * np.sign(d), amp)
    assert np.array_equal(c[:, 0], want)
    assert c.dtype == np.int8
    assert {-3, 3} & set(c[:, 0]) and {-1, 1} & set(c[:, 0]) and 0 in c[:, 0]


def test_stacked_matmul_step_equals_the_stagewise_formulas(exp1):
    _, loop, _, _, dt, _, ref = exp1
    ea = _ExactActuator(loop, dt, None)
    y = ref[30]  # 7 runs at t = 0.3 s
    f, c = ea.field(y, None)
    for kinds in ((0,), (1,), (2,)):  # every actuator mode's L
        for h in (dt, dt / 16):
            got = ea._group(y, f, c, None, ((0, len(y), kinds, h),))[0]
            want = _group_reference(ea, y, f, c, h, kinds)
            assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))


def test_one_call_of_mixed_modes_and_levels_equals_each_group_alone(exp1):
    # the refinement rounds step rows of every level and mode in one call
    _, loop, _, _, dt, _, ref = exp1
    ea = _ExactActuator(loop, dt, None)
    y = np.concatenate([ref[0], ref[30]])  # 14 rows: the start and t = 0.3 s
    f, c = ea.field(y, None)
    assert len(np.unique(np.abs(c[:, 0]))) >= 2  # the start has rows in two modes
    level = np.arange(len(y)) % 3
    got = ea.step(y, f, c, None, dt, level=level)
    for i in range(len(y)):
        one = slice(i, i + 1)
        alone = ea.step(y[one], f[one], c[one], None, dt / 4 ** level[i])
        y1, f1, c1, redo = (a[i : i + 1] for a in got)
        assert np.max(np.abs(y1 - alone[0])) <= 1e-12 * np.max(np.abs(alone[0]))
        # f's actuator row is tau = 1000 times a difference of the states
        scale = float(loop.tau[0]) * np.max(np.abs(alone[0]))
        assert np.max(np.abs(f1 - alone[1])) <= 1e-12 * scale
        assert np.array_equal(c1, alone[2]) and np.array_equal(redo, alone[3])


def test_pendulum_nonlinearities_equal_their_forms_bit_for_bit():
    from tsstudio.plants.base import Nonlinearity
    from tsstudio.plants.pendulum import make_plant

    z = np.random.default_rng(2).uniform(-3.5, 3.5, (2000, 2))
    z[:3, 0] = (0.0, -0.0, 1e-300)  # sinc's guard at 0
    for nl in make_plant().nonlinearities:
        k = len(nl.premises)
        generic = Nonlinearity.from_form(nl.name, nl.premises, nl.form).fn
        assert np.array_equal(nl.fn(z[:, :k]), generic(z[:, :k])), nl.name
