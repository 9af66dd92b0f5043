"""DA LMIs of Ch. 2-3 on both backends (one battery, as cvxpy's sdp helpers)."""

import numpy as np
import pytest

from tsstudio.errors import InfeasibleError
from tsstudio.lmi import ClarabelBackend, CvxpyBackend
from tsstudio.lmi.setpoint import DAData, da_problem, decode
from tsstudio.plants.textbook import PDC_GAINS_2_47
from tsstudio.presets import get_preset
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.solve import solve_da

BACKENDS = [ClarabelBackend, CvxpyBackend]


@pytest.fixture(params=BACKENDS, ids=["clarabel", "cvxpy"])
def backend(request):
    return request.param()


def _syn(name, backend, **changes):
    spec = get_preset(name).spec.replace(**changes)
    return solve_da(spec, backend=backend)


def test_ex_2_2_3_p1_binding_gain(backend):
    # O1, Ex. 2.2.3 P1 (2.46): f2 = [-1.07, -5.06] (+-0.01); det Q = 2.9224 (repro)
    syn = _syn("textbook/ex-2.2.3", backend)
    assert syn.sol.F[1, 0] == pytest.approx([-1.07, -5.06], abs=0.01)
    assert syn.det_Q == pytest.approx(2.9224, rel=5e-3)
    # tangent to the saturation line: f2^T Q f2 = u_max^2
    f2 = syn.sol.F[1, 0]
    assert f2 @ syn.sol.Q @ f2 == pytest.approx(49.0, rel=1e-4)


def test_ex_2_2_3_thesis_f1_is_feasible_at_optimum():
    # O1b: the thesis's f1 = [-2.46, -4.36] satisfies the LMIs with Q* (1e-3 slack)
    syn = _syn("textbook/ex-2.2.3", ClarabelBackend())
    Q, A1, b = syn.sol.Q, syn.model.A[0], syn.model.B[0]
    f1 = np.array([[-2.46, -4.36]])
    X = A1 + b @ f1
    M = X @ Q + Q @ X.T + 1.5 * Q
    assert np.linalg.eigvalsh(M).max() <= 1e-3
    assert (f1 @ Q @ f1.T).item() <= 49.0


@pytest.mark.parametrize(
    ("preset", "det"),
    [
        ("textbook/ex-2.2.3-p2", 12.006),  # P2, repro (thesis Ex. 2.2.3)
        ("textbook/ex-2.2.3-p3", 24.209),  # P3
        ("textbook/ex-3.2.1", 8.9404),  # P5 = P3 + (3.8)
    ],
)
def test_ex_2_2_3_variants(backend, preset, det):
    syn = _syn(preset, backend)
    assert syn.det_Q == pytest.approx(det, rel=5e-3)


def test_p2_p3_cross_the_uod_and_p3_is_larger():
    # O6: P2, P3 cross |x1| = 1.6 (sqrt(Q11) = 2.75, 2.88); det P2 < det P3
    p2 = _syn("textbook/ex-2.2.3-p2", ClarabelBackend())
    p3 = _syn("textbook/ex-2.2.3-p3", ClarabelBackend())
    assert np.sqrt(p2.sol.Q[0, 0]) == pytest.approx(2.749, abs=0.01)
    assert np.sqrt(p3.sol.Q[0, 0]) == pytest.approx(2.876, abs=0.01)
    assert p2.det_Q < p3.det_Q
    # P3 over-saturates: f_i^T Q f_i > u_max^2
    F = PDC_GAINS_2_47
    assert all((F[i] @ p3.sol.Q @ F[i].T).item() > 49 for i in range(2))


def test_decay_rate_shrinks_the_da():
    # O6: det P1(alpha): 0.5 -> 45.19, 1 -> 8.58, 1.5 -> 2.92, 2 -> 1.27, 3 -> 0.351
    expected = {0.5: 45.19, 1.0: 8.58, 1.5: 2.92, 2.0: 1.27, 3.0: 0.351}
    be = CvxpyBackend()  # one compiled structure, re-solved per alpha
    dets = [_syn("textbook/ex-2.2.3", be, alpha=a).det_Q for a in expected]
    assert dets == pytest.approx(list(expected.values()), rel=1e-2)
    assert all(a > b for a, b in zip(dets, dets[1:], strict=False))
    assert len(be._cache) == 1


def test_ex_3_2_2_det_q(backend):
    # O3, Ex. 3.2.2 / Table 3.1 row 1: det Q = 580.33 (+-1 %), Thm 3.2.3 (i = j)
    syn = _syn("textbook/ex-3.2.2", backend)
    assert syn.det_Q == pytest.approx(580.33, rel=1e-2)
    assert syn.solver.lmi_count == 2 * 3 + 2 * 2 + 1
    # the DA over-saturates: some states of it have |u| > u_max (effective saturation)
    assert np.sqrt(syn.sol.Q[2, 2]) > 7.0


def test_ex_3_2_2_all_pairs_is_smaller():
    # Thm 3.2.2 vs 3.2.3: with cross terms det drops (583.7 -> 462.3)
    diag = _syn("textbook/ex-3.2.2", ClarabelBackend())
    allp = _syn("textbook/ex-3.2.2", ClarabelBackend(), pairs="all")
    assert allp.det_Q == pytest.approx(462.3, rel=1e-2)
    assert allp.det_Q < diag.det_Q


def test_pendulum_exp1_reference_figures():
    # Sec. 7.1 exp-1 reference design: det Q ~ 3.11; 48 Lyapunov LMIs
    syn = _syn("pendulum/exp-1", ClarabelBackend())
    assert syn.det_Q == pytest.approx(3.11, rel=5e-3)
    assert syn.solver.status == "optimal"
    lyap = {k: v for k, v in syn.families.items() if k.startswith("Lyapunov")}
    assert list(lyap.values()) == [48], syn.families  # 16 pairs i = j x 3 branches
    assert len(syn.data.pairs) == 16 and all(i == j for i, j in syn.data.pairs)


def test_pendulum_feasible_to_alpha_4_and_not_beyond_5():
    # exp-1 design: feasible up to alpha ~ 4.2
    _syn("pendulum/exp-1", ClarabelBackend(), alpha=4.0)
    with pytest.raises(InfeasibleError, match="Lyapunov"):
        _syn("pendulum/exp-1", ClarabelBackend(), alpha=5.0)


def test_backends_agree_on_pendulum():
    a = _syn("pendulum/exp-1", ClarabelBackend()).det_Q
    b = _syn("pendulum/exp-1", CvxpyBackend()).det_Q
    assert a == pytest.approx(b, rel=5e-3)


def _random_ts(rng, n, m, r):
    """A random open-loop-unstable T-S system with a common B (so i = j applies).

    The centre has spectral abscissa 0.5 and the vertices spread around it.
    """
    A0 = rng.normal(size=(n, n))
    A0 -= (np.linalg.eigvals(A0).real.max() - 0.5) * np.eye(n)
    A = np.stack([A0 + 0.3 * rng.normal(size=(n, n)) for _ in range(r)])
    B = np.repeat(rng.normal(size=(1, n, m)), r, axis=0)
    return A, B


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
@pytest.mark.parametrize("rate", [False, True])
def test_backends_agree_on_random_systems(seed, rate):
    rng = np.random.default_rng(seed)
    n, m, r = 3, 2, 4
    A, B = _random_ts(rng, n, m, r)
    spec = DesignSpec(
        plant="ts-vertices",
        uod={},
        u_max=np.array([1.0, 2.0]),
        alpha=0.2,
        vertices_A=A,
        vertices_B=B,
        state_names=("a", "b", "c"),
        x_max={"a": 1.0, "b": 1.0, "c": 1.0},
        udot_max=np.array([5.0, 5.0]) if rate else None,
        tau=np.array([20.0, 20.0]) if rate else None,
    )
    d1 = solve_da(spec, backend=ClarabelBackend())
    d2 = solve_da(spec, backend=CvxpyBackend())
    assert d1.det_Q == pytest.approx(d2.det_Q, rel=5e-3)


def test_blocks_hold_at_returned_point(backend):
    # the solver's point satisfies every block (scaled form) up to solver tolerance
    syn = _syn("pendulum/exp-1", ClarabelBackend())
    W = syn.W  # diagonal, then sqrtm re-scaled (docs/decisions.md §4.1)
    prob = da_problem(syn.data, W)
    sol = backend.solve(prob)
    assert sol.ok
    assert prob.min_eigenvalues(sol.values).min() >= -1e-7
    dec = decode(syn.data, W, sol.values)
    assert np.linalg.det(dec.Q) == pytest.approx(syn.det_Q, rel=5e-3)


def test_infeasible_names_the_family():
    # a fixed gain that cannot reach the decay rate: the message names the vertex
    data_spec = get_preset("textbook/ex-3.2.2").spec.replace(alpha=50.0)
    with pytest.raises(InfeasibleError, match=r"Lyapunov.*alpha=50.*vertex"):
        solve_da(data_spec)


def test_da_data_counts_match_thm_3_2_2():
    # LMI count r^2 3^m + 2 r m (Thm 3.2.2) and r 3^m + 2 r m (Thm 3.2.3)
    r, n, m = 4, 3, 2
    A = np.zeros((r, n, n))
    B = np.zeros((r, n, m))
    B[:, 1:, :] = np.eye(2)
    K = np.zeros((m, n))
    base = dict(
        A=A,
        B=B,
        u_max=np.ones(m),
        gains=None,
        saturation="over",
        boxes=(),
        alpha=0.0,
        K=K,
        tau=np.ones(m),
        udot_max=np.ones(m),
    )
    diag = DAData(pairs=tuple((i, i) for i in range(r)), **base)
    allp = DAData(pairs=tuple((i, j) for i in range(r) for j in range(r)), **base)
    nb = lambda d: len(da_problem(d, np.eye(n)).blocks)  # noqa: E731
    assert nb(diag) == r * 3**m + 2 * r * m
    assert nb(allp) == r * r * 3**m + 2 * r * m
