"""Symmetry reduction of a rotated vertex family (issue 12, the 360-model problem).

A synthetic family like the Ballbot's yaw grid (Sec. 7.2.3): 4 planar pairs of
states rotated together, A_i = A (isotropic), B_i = R(gamma_i) B, one LQR gain
per vertex (F_i = F_0 R(gamma_i)^T), input boxes (saturation "avoid"), triangular
memberships over a periodic premise (vertex groups (i, i + 1 mod r)).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.lmi import ClarabelBackend, CvxpyBackend, WorkingSetBackend
from tsstudio.lmi.common import common_problem
from tsstudio.lmi.problem import LMIBlock, LMIProblem, MatrixVar, Term, unpack
from tsstudio.lmi.setpoint import da_problem
from tsstudio.lmi.symmetry import (
    Symmetry,
    check_symmetry,
    controller_orbits,
    invariant_basis,
    orbit_representatives,
)
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import solve_da


def rot2(g: float) -> np.ndarray:
    c, s = np.cos(g), np.sin(g)
    return np.array([[c, -s], [s, c]])


def rotation_family(r: int, planar: int = 4, **changes: object) -> DesignSpec:
    """The synthetic rotated family: r yaw cores on a periodic grid.

    States (px, py, ax, ay, vx, vy, wx, wy) for ``planar=4`` (an inverted
    pendulum on a cart in each horizontal direction), (px, py, vx, vy) for 2.
    G rotates every planar pair by 360/r degrees, sigma(i) = i + 1 mod r.
    """
    if planar == 4:
        A0 = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, -2.0, 0, 0], [0, 15.0, 0, 0]])
        B0 = np.array([[0.0], [0.0], [1.0], [-3.0]])
        names = ("px", "py", "ax", "ay", "vx", "vy", "wx", "wy")
    else:
        A0 = np.array([[0.0, 1.0], [0.5, -0.2]])
        B0 = np.array([[0.0], [1.0]])
        names = ("px", "py", "vx", "vy")
    A = np.kron(A0, np.eye(2))
    B = np.kron(B0, np.eye(2))
    R = [np.kron(np.eye(planar), rot2(g)) for g in 2 * np.pi * np.arange(r) / r]
    G = np.kron(np.eye(planar), rot2(2 * np.pi / r))
    sym = Symmetry(
        G, tuple((k + 1) % r for k in range(r)), f"rotation by {360 / r:g} deg"
    )
    spec = DesignSpec(
        plant="ts-vertices",
        uod={},
        u_max=np.array([5.0, 5.0]),
        alpha=0.1,
        gains="lqr",
        saturation="avoid",
        vertices_A=np.stack([A] * r),
        vertices_B=np.stack([Rk @ B for Rk in R]),
        state_names=names,
        vertex_groups=tuple((k, (k + 1) % r) for k in range(r)),
        symmetry=sym,
        mc_runs=20,
        mc_t_end=3.0,
        samples=2000,
    )
    return spec.replace(**changes) if changes else spec


def _invariance(Q: np.ndarray, G: np.ndarray) -> float:
    return float(np.max(np.abs(G @ Q @ G.T - Q)) / np.max(np.abs(Q)))


def test_invariant_basis_dimensions() -> None:
    """4 planar pairs: Q = Qa (x) I2 + Qb (x) J, 10 + 6 = 16 unknowns; 2 pairs: 4."""
    for planar, k in ((4, 16), (2, 4)):
        G = np.kron(np.eye(planar), rot2(np.deg2rad(1.0)))
        U = invariant_basis(G, 2 * planar)
        assert U.shape == (planar * (2 * planar + 1), k)
        v = MatrixVar("Q", 2 * planar, 2 * planar, symmetric=True)
        rng = np.random.default_rng(0)
        Q = unpack(v, U @ rng.normal(size=k))
        assert np.max(np.abs(G @ Q @ G.T - Q)) < 1e-13
    # no symmetry (G = I): every symmetric matrix
    assert invariant_basis(np.eye(3), 3).shape == (6, 6)


def test_orbits_of_group_pairs() -> None:
    r = 360
    perm = tuple((k + 1) % r for k in range(r))
    pairs = sorted(
        {(i, j) for k in range(r) for i in (k, (k + 1) % r) for j in (k, (k + 1) % r)}
    )
    assert len(pairs) == 3 * r
    reps = orbit_representatives(pairs, perm, controllers=(0,))
    assert reps == ((0, 0), (1, 0), (359, 0))  # controller 0 in each
    orb = controller_orbits(range(r), perm)
    assert orb[0] == (0, 0) and orb[17] == (0, 17)
    with pytest.raises(ValueError, match="not invariant"):
        orbit_representatives(pairs[:-1], perm)


def test_reduced_direct_path_matches_full_problem() -> None:
    """r = 12: the reduced problem (5 blocks) and the full one (60) agree on det Q."""
    spec = rotation_family(12)
    red = solve_da(spec, backend=ClarabelBackend())
    full = solve_da(spec.replace(symmetry=None), backend=ClarabelBackend())
    # 3 pair orbits (i, i), (i, i+1), (i+1, i) + one controller's 2 input boxes
    assert red.solver.lmi_count == 5
    assert red.solver.reduced_from == 60 == full.solver.lmi_count
    assert full.solver.reduced_from == 0
    assert abs(red.det_Q / full.det_Q - 1) < 1e-4
    assert _invariance(red.sol.Q, spec.symmetry.G) < 1e-9
    assert any("symmetry reduction" in n and "5 of the 60" in n for n in red.notes)
    # the gains of every controller are the LQR ones (fixed)
    np.testing.assert_allclose(red.sol.F, full.sol.F, rtol=1e-7, atol=1e-9)


def test_reduced_design_is_certified_on_every_pair() -> None:
    spec = rotation_family(12)
    d = synthesize(spec, backend=ClarabelBackend())
    v = d.verification
    assert v.verdict == "certified"
    # 36 group pairs (3 r) + 12 controllers x 2 input boxes, all checked
    assert v.lmi_checked == 36 + 24
    assert v.min_margin > 0
    assert d.solver.lmi_count == 5 and d.solver.reduced_from == 60


def test_reduced_cvxpy_backend() -> None:
    spec = rotation_family(12)
    red = solve_da(spec, backend=CvxpyBackend())
    full = solve_da(spec.replace(symmetry=None), backend=ClarabelBackend())
    assert red.solver.name.startswith("cvxpy")
    assert red.solver.lmi_count == 5
    assert abs(red.det_Q / full.det_Q - 1) < 1e-4
    assert _invariance(red.sol.Q, spec.symmetry.G) < 1e-9


def test_two_planar_pairs_r24() -> None:
    spec = rotation_family(24, planar=2, u_max=np.array([2.0, 2.0]))
    red = solve_da(spec, backend=ClarabelBackend())
    full = solve_da(spec.replace(symmetry=None), backend=ClarabelBackend())
    assert red.solver.lmi_count == 5 and full.solver.lmi_count == 3 * 24 + 2 * 24
    assert abs(red.det_Q / full.det_Q - 1) < 1e-4
    assert _invariance(red.sol.Q, spec.symmetry.G) < 1e-9


def test_not_invariant_family_is_refused() -> None:
    spec = rotation_family(12)
    B = spec.vertices_B.copy()
    B[3, 2, 0] += 1e-3
    with pytest.raises(SpecError, match=r"design\.symmetry.*B_sigma"):
        solve_da(spec.replace(vertices_B=B))
    # LQR weights that are not rotation invariant: F_sigma(j) != F_j G^-1
    Qw = np.diag([2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    with pytest.raises(SpecError, match=r"design\.symmetry.*LQR weights"):
        solve_da(spec.replace(lqr_Q=Qw))
    # a square state box is not invariant under a 30 degree rotation
    with pytest.raises(SpecError, match=r"design\.symmetry.*state boxes"):
        solve_da(spec.replace(x_max={"px": 1.0, "py": 1.0}))
    # a wrong size of G or of the permutation
    bad = Symmetry(np.eye(4), spec.symmetry.perm)
    with pytest.raises(SpecError, match=r"design\.symmetry\.G"):
        solve_da(spec.replace(symmetry=bad))
    with pytest.raises(SpecError, match=r"design\.symmetry\.perm"):
        Symmetry(spec.symmetry.G, (0, 0, 1))
    # pairs not closed under sigma: all pairs of a chain without the wrap-around
    chain = tuple((k, k + 1) for k in range(11))
    with pytest.raises(SpecError, match=r"design\.symmetry"):
        solve_da(spec.replace(vertex_groups=chain))


def test_check_symmetry_returns_residual() -> None:
    spec = rotation_family(12)
    A, B = spec.vertices_A, spec.vertices_B
    res = check_symmetry(spec.symmetry, A, B, None, ())
    assert 0 <= res < 1e-12


def _antistable(r: int, **changes: object) -> DesignSpec:
    """2 planar pairs, A0 with eigenvalues 0.5 and 0.3 (the DA is bounded for
    any gains), co-designed gains."""
    A = np.kron(np.array([[0.5, 1.0], [0.0, 0.3]]), np.eye(2))
    B = np.kron(np.array([[0.0], [1.0]]), np.eye(2))
    Bs = [np.kron(np.eye(2), rot2(g)) @ B for g in 2 * np.pi * np.arange(r) / r]
    return rotation_family(
        r,
        planar=2,
        gains="co-design",
        u_max=np.array([2.0, 2.0]),
        vertices_A=np.stack([A] * r),
        vertices_B=np.stack(Bs),
        **changes,
    )


@pytest.mark.parametrize("saturation", ["avoid", "over"])
def test_codesigned_gains_are_transported(saturation: str) -> None:
    """Co-designed F_j (avoid) or auxiliary H_j (over): only the representative
    controller's variables are solved; the others are G_c G^-k, and the design
    is certified on every pair and every controller's boxes."""
    r = 12
    spec = _antistable(r, saturation=saturation)
    red = solve_da(spec, backend=ClarabelBackend())
    full = solve_da(spec.replace(symmetry=None), backend=ClarabelBackend())
    assert abs(red.det_Q / full.det_Q - 1) < 1e-4
    assert red.solver.reduced_from == full.solver.lmi_count
    Gi = np.linalg.inv(spec.symmetry.G)
    gains = red.sol.F if saturation == "avoid" else red.sol.H
    for j in range(r):
        np.testing.assert_allclose(gains[(j + 1) % r], gains[j] @ Gi, atol=1e-9)
    d = synthesize(spec, backend=ClarabelBackend())
    assert d.verification.verdict == "certified"
    assert d.verification.lmi_checked == full.solver.lmi_count


def _tiny(subspace: dict | None = None) -> LMIProblem:
    n = 2
    v = MatrixVar("Q", n, n, symmetric=True)
    # 1 - e^T Q e >= 0 for e = (1, 0) and (0, 1): Q <= boxes
    blocks = []
    for e in np.eye(n):
        L = np.zeros((n + 1, n))
        L[1:] = np.eye(n)
        R = np.zeros((n, n + 1))
        R[:, 1:] = 0.5 * np.eye(n)
        L2 = np.zeros((n + 1, n))
        L2[0] = e
        R2 = np.zeros((n, n + 1))
        R2[:, 1:] = np.eye(n)
        C = np.zeros((n + 1, n + 1))
        C[0, 0] = 1.0
        blocks.append(LMIBlock("box", str(e), C, (Term("Q", L, R), Term("Q", L2, R2))))
    return LMIProblem((v,), tuple(blocks), "Q", subspace or {})


def test_subspace_problem_layer() -> None:
    plain = _tiny()
    assert plain.subspace == {}
    assert (
        len(plain.structure_key()) == 3
    )  # the key of a problem without one is unchanged
    U = invariant_basis(rot2(np.pi / 2), 2)  # Q = q I
    red = _tiny({"Q": U})
    assert (
        len(red.structure_key()) == 4 and red.structure_key() != plain.structure_key()
    )
    for be in (ClarabelBackend(), CvxpyBackend()):
        s = be.solve(red)
        assert s.ok
        np.testing.assert_allclose(s.values["Q"], np.eye(2), atol=1e-5)
    f = ClarabelBackend().feasibility(red)
    assert f.objective > 0
    Q = f.values["Q"]
    assert abs(Q[0, 1]) < 1e-9 and abs(Q[0, 0] - Q[1, 1]) < 1e-9
    with pytest.raises(ValueError, match="subspace"):
        LMIProblem(plain.variables, plain.blocks, "Q", {"Q": np.zeros((2, 1))})
    with pytest.raises(ValueError, match="subspace"):
        WorkingSetBackend(ClarabelBackend()).solve(red)


def test_common_problem_refuses_symmetry() -> None:
    spec = rotation_family(6, planar=2)
    syn = solve_da(spec, backend=ClarabelBackend())
    data = syn.data
    assert data.symmetry is not None
    assert len(da_problem(data, syn.W).blocks) == 5
    with pytest.raises(ValueError, match="DAData.symmetry"):
        common_problem([data], syn.W)
    plain = dataclasses.replace(data, symmetry=None)
    assert len(common_problem([plain], syn.W).blocks) == 3 * 6 + 2 * 6


def test_infeasible_reduced_problem_is_proven() -> None:
    """A 90 degree grid with co-designed gains: one gain cannot serve B and R(90) B.

    The reduced problem's Farkas ray proves the full problem infeasible (an
    invariant point exists whenever any does: the averaging argument); the
    full problem agrees.
    """
    from tsstudio.errors import InfeasibleError

    spec = rotation_family(
        4,
        planar=2,
        gains="co-design",
        u_max=np.array([2.0, 2.0]),
        x_max={s: 1.0 for s in ("px", "py", "vx", "vy")},  # a square: 90 deg invariant
    )
    with pytest.raises(InfeasibleError) as red:
        solve_da(spec, backend=ClarabelBackend())
    assert red.value.certificate is not None and red.value.certificate.ok
    with pytest.raises(InfeasibleError):
        solve_da(spec.replace(symmetry=None), backend=ClarabelBackend())


def test_a_symmetry_of_infinite_order_is_refused() -> None:
    """|det G| = 1 is not enough: G = diag(2, 1/2, 1) generates an infinite group,
    the averaging argument fails, and the reduced problem could be 'proven'
    infeasible while Q = I/2 satisfies every full LMI (review of issue 12)."""
    G = np.diag([2.0, 0.5, 1.0])
    A = -np.eye(3)[None].repeat(2, axis=0)
    B = np.array([[0.0], [0.0], [1.0]])[None].repeat(2, axis=0)
    F = np.array([[0.0, 0.0, -1.0]])[None].repeat(2, axis=0)
    with pytest.raises(SpecError, match="finite symmetry group"):
        check_symmetry(Symmetry(G=G, perm=(1, 0)), A, B, F, ())
    # the rotation by 1 deg with the 360-cycle passes (G^360 = I)
    c, s = np.cos(np.pi / 180), np.sin(np.pi / 180)
    R = np.array([[c, -s], [s, c]])
    Ai = np.zeros((360, 2, 2))
    Bi = np.stack([np.linalg.matrix_power(R, k) @ [[1.0], [0.0]] for k in range(360)])
    res = check_symmetry(
        Symmetry(G=R, perm=tuple((i + 1) % 360 for i in range(360))), Ai, Bi, None, ()
    )
    assert res < 1e-12
