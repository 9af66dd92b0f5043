"""Error dynamics in T-S form (Ch. 9) and the Ch. 12 error models: O6, O9, O11."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.model.sector import sector_model
from tsstudio.plants.textbook import ex_9_2_1
from tsstudio.plants.vtol import VtolParams, augmented_field
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.verify import verify
from tsstudio.tracking.error import (
    VTOL_F_12_21,
    between_margin,
    design_error,
    ex_9_2_1_spec,
    lo_error_model,
    pendulum_error_model,
    project_gain,
    senl_bounds,
    senl_error_model,
    senl_from_path,
    vtol_command,
    vtol_error_model,
    vtol_jacobians,
)
from tsstudio.tracking.vtol import evaluate, evasive_trajectory

# -- Thm 9.2.1: LO over time -----------------------------------------------------


def _A(t: float) -> np.ndarray:
    """Jacobian of x2' = (x1^2 + 1) x2 + u (Ex. 2.2.3) along x1T = t, x2T = 1."""
    return np.array([[0.0, 1.0], [2.0 * t, t**2 + 1.0]])


def _B(t: float) -> np.ndarray:
    return np.array([[0.0], [1.0]])


def test_lo_samples_memberships_and_groups() -> None:
    m = lo_error_model(_A, _B, 0.0, 1.5, 4)
    assert m.kind == "lo-time" and m.r == 4 and m.n == 2 and m.m == 1
    np.testing.assert_allclose(m.t, [0.0, 0.5, 1.0, 1.5])
    for i, t in enumerate(m.t):
        np.testing.assert_array_equal(m.A[i], _A(t))
    # the error input matrix is -df/du (u = u_T + u_e, decisions §1)
    np.testing.assert_array_equal(m.B, -m.B_plant)
    h = m.weights([0.0, 0.25, 0.5, 1.4, 1.5, 2.0])
    np.testing.assert_allclose(h.sum(axis=1), 1.0)
    np.testing.assert_allclose(h[0], [1, 0, 0, 0])
    np.testing.assert_allclose(h[1], [0.5, 0.5, 0, 0])
    np.testing.assert_allclose(h[3], [0, 0, 0.2, 0.8])
    np.testing.assert_allclose(h[5], [0, 0, 0, 1])  # beyond te: the last model
    assert m.groups == ((0, 1), (1, 2), (2, 3))
    assert "exact at its r = 4 samples" in m.covers


def test_lo_from_sampled_arrays_interpolates() -> None:
    grid = np.linspace(0.0, 1.5, 301)
    A = np.stack([_A(t) for t in grid])
    B = np.stack([_B(t) for t in grid])
    m = lo_error_model(A, B, 0.0, 1.5, 4, t_grid=grid)
    ref = lo_error_model(_A, _B, 0.0, 1.5, 4)
    np.testing.assert_allclose(m.A, ref.A, atol=1e-12)
    # samples exactly at the r times need no grid
    m2 = lo_error_model(ref.A, ref.B_plant, 0.0, 1.5, 4)
    np.testing.assert_array_equal(m2.A, ref.A)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(t0=0.0, te=1.0, r=1), "r:"),
        (dict(t0=1.0, te=1.0, r=3), "te:"),
        (dict(t0=0.0, te=np.inf, r=3), "te:"),
    ],
)
def test_lo_bad_interval(kwargs: dict, field: str) -> None:
    with pytest.raises(SpecError, match=field):
        lo_error_model(_A, _B, **kwargs)


def test_lo_bad_arrays() -> None:
    A = np.zeros((5, 2, 2))
    with pytest.raises(SpecError, match="A_of_t: 5 samples without t_grid"):
        lo_error_model(A, np.zeros((4, 2, 1)), 0.0, 1.0, 4)
    with pytest.raises(SpecError, match="t_grid: covers"):
        lo_error_model(A, np.zeros((5, 2, 1)), 0.0, 2.0, 4, t_grid=np.linspace(0, 1, 5))
    with pytest.raises(SpecError, match="A_of_t: non-finite"):
        lo_error_model(lambda t: np.full((2, 2), np.nan), _B, 0.0, 1.0, 3)
    with pytest.raises(SpecError, match="need \\(n, n\\) and \\(n, m\\)"):
        lo_error_model(lambda t: np.zeros((2, 3)), _B, 0.0, 1.0, 3)
    m = lo_error_model(_A, _B, 0.0, 1.0, 3)
    with pytest.raises(SpecError, match="u_max: got"):
        m.spec(u_max=[-1.0])
    with pytest.raises(SpecError, match="F: shape"):
        m.closed_loop(np.zeros((1, 3)))


def test_lo_design_verdict_covers_the_samples() -> None:
    m = lo_error_model(_A, _B, 0.0, 1.0, 4)
    ed = design_error(
        m, u_max=[2.0], alpha=0.5, A_of_t=_A, B_of_t=_B, between_samples=101
    )
    ver = ed.design.verification
    # the pipeline's verdict covers the LO vertex model (as the Ballbot's T-S units)
    assert ed.verdict == "certified"
    assert ver.lmi_ok and ver.mc_violations == 0
    assert ed.covers == m.covers and "samples" in ed.design.spec.note
    # between the samples: the blended gains on the true A(t) keep a spare decay
    assert ed.between_margin is not None and ed.between_samples == 101
    assert ed.between_margin > 0.0
    # at the 4 samples themselves (the vertices i = j of the LMIs)
    assert between_margin(m, ed.design, _A, _B, samples=4) > 0.5
    # the same checks refute a design whose gains have the wrong sign
    bad = dataclasses.replace(ed.design, gains=-ed.design.gains)
    loop = dataclasses.replace(ed.design.loop, gains=-ed.design.gains)
    v2 = verify(bad, ed.design.synthesis, loop, samples=2000, mc_runs=20)
    assert v2.verdict == "refuted" and v2.counterexample is not None
    assert between_margin(m, bad, _A, _B, samples=21) < 0.0


# -- Thm 9.2.2: SE-NL over the trajectory's bounds; Ex. 9.2.1 ----------------------


def test_o9_ex_9_2_1_bounds() -> None:
    # a reference inside the box x1T in [0, 1], x2T in [1, 2] reaching its corners
    t = np.linspace(0.0, 1.0, 1001)
    x1, x2 = t, 1.0 + t

    def theta(tt: np.ndarray) -> np.ndarray:
        return np.stack([x1**2 + 1.0, x1 + x2], axis=1)

    b = senl_bounds(theta, t)
    assert b.names == ("theta1", "theta2") and b.r == 4
    np.testing.assert_allclose(b.lo, [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(b.hi, [2.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(b.t_min, [0.0, 0.0])
    np.testing.assert_allclose(b.t_max, [1.0, 1.0])
    # the plant's proven sector bounds on the UoD box agree (r = 4)
    plant = ex_9_2_1()
    sm = sector_model(plant, {"x1T": (0.0, 1.0), "x2T": (1.0, 2.0)})
    assert sm.r == 4
    assert [(s.lo, s.hi) for s in sm.bounds] == [
        pytest.approx((1.0, 2.0), abs=1e-9),
        pytest.approx((1.0, 3.0), abs=1e-9),
    ]
    assert all(s.proven for s in sm.bounds)
    em = senl_error_model(plant.A_of, plant.B_of, b, ("e1", "e2"), ("u_e",))
    np.testing.assert_allclose(em.A, sm.A, atol=1e-9)
    np.testing.assert_allclose(em.B_plant, sm.B, atol=1e-9)
    np.testing.assert_allclose(em.A[:, 1, 1], [1, 2, 1, 2])  # min-first, theta1 fastest
    np.testing.assert_allclose(em.B_plant[:, 1, 0], [1, 1, 3, 3])
    assert "theta1 in [1, 2]" in em.covers and "theta2 in [1, 3]" in em.covers


def test_senl_bounds_bad_input() -> None:
    with pytest.raises(SpecError, match="t: got 1 times"):
        senl_bounds(np.ones((1, 2)), [0.0])
    with pytest.raises(SpecError, match="theta_of_t: 3 rows for 4 times"):
        senl_bounds(np.ones((3, 2)), np.arange(4.0))
    with pytest.raises(SpecError, match="theta_of_t: non-finite"):
        senl_bounds(np.array([1.0, np.nan]), [0.0, 1.0])


def test_ex_9_2_1_synthesises_certified_and_can_be_refuted() -> None:
    d = synthesize(ex_9_2_1_spec(u_max=1.0, alpha=0.2))
    ver = d.verification
    assert ver.verdict == "certified", ver.reasons
    assert ver.lmi_ok and ver.bounds_proven and ver.vdot_ok
    assert ver.mc_runs == 100 and ver.mc_violations == 0
    assert any("exogenous" in line and "x1T in [0, 1]" in line for line in ver.reasons)
    # the vertex blends sampled are premise values inside the bounds (4 vertices)
    assert d.loop.sample_weights(8, np.random.default_rng(0)).shape == (8, 4)
    # the same verification refutes the wrong-signed gains
    bad = dataclasses.replace(d, gains=-d.gains)
    loop = dataclasses.replace(d.loop, gains=-d.gains)
    v2 = verify(bad, d.synthesis, loop, samples=2000, mc_runs=20)
    assert v2.verdict == "refuted"


def test_ex_9_2_1_the_briefs_call() -> None:
    from tsstudio import api
    from tsstudio.api import DesignSpec

    d = api.synthesize(
        DesignSpec(
            plant="textbook/ex-9.2.1",
            uod={"x1T": (0, 1), "x2T": (1, 2)},
            u_max=[1.0],
            mc_runs=50,
            samples=5000,
        )
    )
    assert d.verification.ok and d.model.r == 4


# -- Sec. 12.3: the VTOL error model and the gain (12.21), O6 ------------------------


@pytest.fixture(scope="module")
def vtol():  # noqa: ANN201
    traj = evasive_trajectory()
    return traj, vtol_error_model(traj, r=11)


def test_vtol_error_model_shape(vtol) -> None:  # noqa: ANN001
    traj, m = vtol
    assert traj.t_e == pytest.approx(10.0, abs=0.05)
    assert m.r == 11 and m.n == 6 and m.n_hat == 8 and m.m == 2
    np.testing.assert_allclose(m.t, np.linspace(0.0, traj.t_e, 11))
    assert m.state_names[:2] == ("e_x", "e_x_dot") and m.state_names[4] == "e_theta"
    np.testing.assert_allclose(m.tau, [10.0, 10.0])
    Ah = m.A_hat
    assert Ah.shape == (11, 8, 8) and m.K.shape == (2, 8)
    np.testing.assert_allclose(Ah[:, :6, 6:], m.B)
    # hover at both ends: theta = 0, u = [g, 0]
    np.testing.assert_allclose(m.A[0, 1, 4], -9.81, atol=1e-9)
    np.testing.assert_allclose(m.A[-1, 1, 4], -9.81, atol=1e-6)
    # the mid-sample (t = 5 s) passes theta = 0 at speed
    out = evaluate(traj.coefficients, traj.t_e, np.array([5.0]))
    np.testing.assert_allclose(
        m.A[5], vtol_jacobians(out["x"][:, 0], out["u"][:, 0])[0]
    )


def test_o6_hover_abscissa_and_sign(vtol) -> None:  # noqa: ANN001
    _, m = vtol
    Fp = project_gain(VTOL_F_12_21)
    np.testing.assert_array_equal(Fp[:, :6], VTOL_F_12_21[:, :6])
    np.testing.assert_array_equal(Fp[:, 6:], -VTOL_F_12_21[:, 6:])
    ab = m.abscissae(Fp)
    assert ab[0] == pytest.approx(-0.552, abs=0.01)  # hover (O6)
    assert ab[-1] == pytest.approx(-0.552, abs=0.01)
    # the printed F with the other sign: poles near +423 and +155
    ev = np.sort(np.linalg.eigvals(m.closed_loop(-Fp)[0]).real)
    assert ev[-1] == pytest.approx(423.4, abs=1.0)
    assert ev[-2] == pytest.approx(154.9, abs=1.0)


def test_o6_along_the_trajectory(vtol) -> None:  # noqa: ANN001
    _, m = vtol
    ab = m.abscissae(project_gain(VTOL_F_12_21))
    # every one of the 11 sampled closed loops is stable, but NOT all keep
    # Re <= -0.33 (= -alpha/2 for alpha = 2 alpha_L): at t = 3 s and 4 s
    # (|theta_T| = 0.83 and 0.75 rad, beyond O6's |theta| <= 0.6) they do not
    # (decisions.md §11.e); numbers found:
    found = [-0.5516, -0.5086, -0.3810, -0.0671, -0.1725, -0.5422,
             -0.3954, -0.3865, -0.4437, -0.5774, -0.5516]  # fmt: skip
    np.testing.assert_allclose(ab, found, atol=2e-4)
    assert np.all(ab < 0.0)
    assert np.flatnonzero(ab > -0.33).tolist() == [3, 4]


def test_vtol_command_is_the_model_gain(vtol) -> None:  # noqa: ANN001
    """v = v_T + F (x_hat_T - x_hat) linearised on (12.14) + (3.10): the loop."""
    traj, m = vtol
    p = VtolParams()
    k = 3
    out = evaluate(traj.coefficients, traj.t_e, np.array([m.t[k]]))
    xT = np.r_[out["x"][:, 0], out["u"][:, 0]]
    vT = out["v"][:, 0]

    def f(xh: np.ndarray) -> np.ndarray:
        return augmented_field(xh, vtol_command(xh, xT, vT), p)

    J = np.zeros((8, 8))
    h = 1e-6
    for j in range(8):
        d = np.zeros(8)
        d[j] = h
        J[:, j] = (f(xT + d) - f(xT - d)) / (2 * h)
    # e_hat = [x_T - x; u - u_T] = S (x_hat - x_hat_T), S = diag(-I6, I2)
    S = np.diag(np.r_[-np.ones(6), np.ones(2)])
    np.testing.assert_allclose(
        S @ J @ S, m.closed_loop(project_gain(VTOL_F_12_21))[k], atol=1e-5
    )
    with pytest.raises(SpecError, match="x_hat / x_hat_T: last axis 6"):
        vtol_command(np.zeros(6), np.zeros(8), np.zeros(2))


def test_vtol_bad_r() -> None:
    with pytest.raises(SpecError, match="r: got 1"):
        vtol_error_model(evasive_trajectory(), r=1)


# -- Sec. 12.1: the pendulum (O11) ---------------------------------------------------


def test_pendulum_error_model_o11() -> None:
    m = pendulum_error_model()
    assert m.kind == "lti" and m.r == 1 and m.n == 4 and m.tau is None
    A, b = m.A[0], m.B_plant[0, :, 0]
    assert A[2, 0] == pytest.approx(0.18095, abs=1e-4)
    assert A[2, 2] == pytest.approx(-142.0029, abs=1e-4)
    assert A[3, 0] == pytest.approx(38.9258, abs=1e-4)
    assert A[3, 2] == pytest.approx(-553.2579, abs=1e-4)
    assert b[2] == pytest.approx(4.20281, abs=1e-4)
    assert b[3] == pytest.approx(16.3746, abs=1e-4)
    np.testing.assert_allclose(m.B[0, :, 0], -b)
    ev = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(ev, [-142.0078, -6.1797, 0.0, 6.1847], atol=1e-3)


def test_vtol_lo_design_and_between_samples(vtol) -> None:  # noqa: ANN001
    """Sec. 12.3 steps 3/4 on the r = 11 model: the static split of Table 12.2 by
    (12.17)/(12.18) (25 - 15, 45 - 30), over-saturating DA, alpha = 0.66."""
    traj, m = vtol

    def jac(t: float) -> tuple[np.ndarray, np.ndarray]:
        o = evaluate(traj.coefficients, traj.t_e, np.array([t]))
        return vtol_jacobians(o["x"][:, 0], o["u"][:, 0])

    ed = design_error(
        m,
        u_max=[25.0, 25.0],
        udot_max=[45.0, 45.0],
        feedforward_max=[15.0, 15.0],
        feedforward_rate_max=[30.0, 30.0],
        alpha=0.66,
        A_of_t=lambda t: jac(t)[0],
        B_of_t=lambda t: jac(t)[1],
        between_samples=201,
        mc_runs=20,
        samples=2000,
    )
    assert ed.verdict == "certified"  # on the LO model (the 11 samples)
    np.testing.assert_allclose(ed.design.spec.u_max, [10.0, 10.0])  # (2.50)
    np.testing.assert_allclose(ed.design.spec.udot_max, [15.0, 15.0])
    assert ed.design.model.n == 8 and ed.design.gains.shape == (11, 2, 8)
    # between the samples the decay claim is not kept, V still decays (found:
    # -0.123 1/s at r = 11; -0.033 at r = 21, -0.007 at r = 41, decisions §11.e)
    assert ed.between_margin == pytest.approx(-0.123, abs=0.02)
    assert ed.between_decay == pytest.approx(0.537, abs=0.02)
    assert any("does NOT keep" in line for line in ed.reasons())


def test_ex_9_2_1_preset() -> None:
    from tsstudio.presets import get_preset, preset_names

    assert "textbook/ex-9.2.1" in preset_names()
    spec = get_preset("textbook/ex-9.2.1").spec
    assert spec.plant == "textbook/ex-9.2.1"
    assert spec.uod == ex_9_2_1_spec().uod
    d = synthesize(spec.replace(mc_runs=20, samples=2000))
    assert d.verification.verdict == "certified" and d.model.r == 4


def test_senl_from_path_ex_9_2_1_and_vtol(vtol) -> None:  # noqa: ANN001
    # Ex. 9.2.1 along x1T = t, x2T = 1 + t: the varying entries A[1,1], B[1,0]
    t = np.linspace(0.0, 1.0, 501)

    def A(tt: float) -> np.ndarray:
        return np.array([[0.0, 1.0], [0.0, tt**2 + 1.0]])

    def b(tt: float) -> np.ndarray:
        return np.array([[0.0], [tt + 1.0 + tt]])

    em = senl_from_path(A, b, t)
    assert em.kind == "se-nl" and em.r == 4
    assert em.theta_names == ("A[1,1]", "B[1,0]")
    np.testing.assert_allclose(em.theta_lo, [1.0, 1.0])
    np.testing.assert_allclose(em.theta_hi, [2.0, 3.0])
    plant = ex_9_2_1()
    sm = sector_model(plant, {"x1T": (0.0, 1.0), "x2T": (1.0, 2.0)})
    np.testing.assert_allclose(em.A, sm.A, atol=1e-12)
    np.testing.assert_allclose(em.B_plant, sm.B, atol=1e-12)
    # the VTOL along its trajectory: 6 varying entries (x'' and y'' rows), r = 64
    traj, _ = vtol
    out = evaluate(traj.coefficients, traj.t_e, traj.t[::10])
    AB = [
        vtol_jacobians(out["x"][:, k], out["u"][:, k]) for k in range(out["x"].shape[1])
    ]
    ev = senl_from_path(
        np.stack([a for a, _ in AB]), np.stack([bb for _, bb in AB]), traj.t[::10]
    )
    assert ev.r == 64 and ev.theta_names == (
        "A[1,4]",
        "A[3,4]",
        "B[1,0]",
        "B[1,1]",
        "B[3,0]",
        "B[3,1]",
    )
    with pytest.raises(SpecError, match="t: got 1 times"):
        senl_from_path(A, b, [0.0])


def test_design_error_split_bad_input() -> None:
    m = lo_error_model(_A, _B, 0.0, 1.0, 3)
    with pytest.raises(SpecError, match="feedforward_max\\[0\\] = 2: leaves no share"):
        design_error(m, u_max=[2.0], feedforward_max=[2.0])
    with pytest.raises(SpecError, match="feedforward_rate_max: needs udot_max"):
        design_error(m, u_max=[2.0], feedforward_rate_max=[1.0])


def test_ex_9_2_1_two_paths_same_da() -> None:
    """The registry plant (the thesis's u_e = u_T - u of (9.2)) and the error
    model of the sampled path (the studio's u = u_T + u_e) give the same DA and
    opposite gains."""
    t = np.linspace(0.0, 1.0, 501)
    em = senl_from_path(
        lambda tt: np.array([[0.0, 1.0], [0.0, tt**2 + 1.0]]),
        lambda tt: np.array([[0.0], [2.0 * tt + 1.0]]),
        t,
    )
    ed = design_error(em, u_max=[1.0], mc_runs=20, samples=2000)
    d = synthesize(ex_9_2_1_spec(mc_runs=20, samples=2000))
    assert ed.verdict == d.verification.verdict == "certified"
    np.testing.assert_allclose(ed.design.P, d.P, rtol=1e-6)
    np.testing.assert_allclose(ed.design.gains, -d.gains, rtol=1e-6)
    assert "theta2" not in em.covers and "B[1,0] in [1, 3]" in em.covers
