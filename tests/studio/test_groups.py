"""Vertex groups: which vertices can be active together (issue 12).

Triangular LO memberships over one premise blend neighbours only; over a
periodic premise (the Ballbot's yaw, Sec. 7.2.3 (7.27)-(7.30)) the last core
neighbours the first. The pairs, the verification and the sampling use that.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.studio.test_symmetry import rotation_family
from tsstudio.errors import SpecError
from tsstudio.lmi import ClarabelBackend
from tsstudio.model.tsmodel import GridBlending, TSModel, vertex_model
from tsstudio.sim.loop import ClosedLoop, group_weights
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.solve import build_model, lyapunov_pairs, solve_da
from tsstudio.synthesis.verify import needed_pairs

R = 360
CORES = np.deg2rad(np.arange(R, dtype=float))


def periodic() -> GridBlending:
    return GridBlending(premise=0, cores=CORES, period=2 * np.pi)


def test_periodic_triangular_weights() -> None:
    g = periodic()
    rng = np.random.default_rng(1)
    z = rng.uniform(-20, 20, size=(2000, 1))
    w = g.weights(z)
    assert w.shape == (2000, R)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(w >= 0) and np.all((w > 0).sum(axis=1) <= 2)
    # 359.5 deg blends cores 359 and 0 half and half; so does -0.5 deg
    for deg in (359.5, -0.5, 719.5):
        h = g.weights(np.array([[np.deg2rad(deg)]]))[0]
        assert set(np.flatnonzero(h)) == {359, 0}
        np.testing.assert_allclose(h[[359, 0]], [0.5, 0.5], atol=1e-9)
    h = g.weights(np.array([[np.deg2rad(720.25)]]))[0]
    np.testing.assert_allclose(h[[0, 1]], [0.75, 0.25], atol=1e-9)
    h = g.weights(np.array([[np.deg2rad(37.0)]]))[0]
    assert h[37] == pytest.approx(1.0)
    # trapezoids wrap the same way: the flat tops around every core
    tz = GridBlending(
        premise=0, cores=CORES, shape="trapezoid", plateau=0.5, period=2 * np.pi
    )
    h = tz.weights(np.array([[np.deg2rad(359.9)], [np.deg2rad(359.5)]]))
    assert h[0, 0] == pytest.approx(1.0)
    np.testing.assert_allclose(h[1, [359, 0]], [0.5, 0.5], atol=1e-9)
    # the nonzero weights are neighbours on the circle (one group)
    for row in w:
        nz = np.flatnonzero(row)
        assert nz.size == 1 or nz[1] - nz[0] in (1, R - 1)


def test_groups_of_grid_blending() -> None:
    g = periodic()
    gr = g.groups()
    assert len(gr) == R and gr[0] == (0, 1) and gr[-1] == (359, 0)
    plain = GridBlending(premise=0, cores=np.array([0.0, 1.0, 2.0]))
    assert plain.groups() == ((0, 1), (1, 2))
    # unchanged without a period: clipped outside the outer cores
    np.testing.assert_allclose(
        plain.weights(np.array([[-1.0], [0.25], [1.5], [9.0]])),
        [[1, 0, 0], [0.75, 0.25, 0], [0, 0.5, 0.5], [0, 0, 1]],
    )
    with pytest.raises(ValueError, match="period"):
        GridBlending(premise=0, cores=np.array([0.0, 1.0, 2.0]), period=1.5)


def test_tsmodel_groups() -> None:
    A = np.zeros((R, 2, 2))
    B = np.zeros((R, 2, 1))
    m = TSModel(A, B, np.zeros((R, 2)), ("a", "b"), ("u",), None, periodic(), {})
    assert m.groups is not None and len(m.groups) == R
    v = vertex_model(A[:3], B[:3], ("a", "b"), ("u",))
    assert v.groups is None
    v2 = vertex_model(A[:3], B[:3], ("a", "b"), ("u",), groups=((0, 1), (1, 2)))
    assert v2.groups == ((0, 1), (1, 2))


def test_lyapunov_pairs_with_groups() -> None:
    r = 24
    spec = rotation_family(r, planar=2)
    model = build_model(spec)
    assert model.groups == spec.vertex_groups
    pairs = lyapunov_pairs(spec, model)
    assert len(pairs) == 3 * r
    assert (r - 1, 0) in pairs and (0, r - 1) in pairs and (0, 2) not in pairs
    # without groups: all r^2; with a common B: the diagonal
    assert (
        len(lyapunov_pairs(spec, build_model(spec.replace(vertex_groups=None))))
        == r * r
    )
    common = spec.replace(vertices_B=np.repeat(spec.vertices_B[:1], r, axis=0))
    assert lyapunov_pairs(common, build_model(common)) == tuple(
        (i, i) for i in range(r)
    )
    # the actuator-augmented model keeps the groups
    aug = spec.replace(udot_max=np.array([10.0, 10.0]), tau=np.array([50.0, 50.0]))
    assert build_model(aug).groups == spec.vertex_groups


def test_vertex_groups_validation() -> None:
    spec = rotation_family(6, planar=2)
    with pytest.raises(SpecError, match=r"design\.vertex_groups.*not in 0\.\.5"):
        build_model(spec.replace(vertex_groups=((0, 6),)))
    with pytest.raises(
        SpecError, match=r"design\.vertex_groups: vertex 5 is in no group"
    ):
        build_model(spec.replace(vertex_groups=((0, 1), (2, 3, 4))))
    with pytest.raises(
        SpecError, match=r"design\.vertex_groups: only for a ts-vertices"
    ):
        build_model(
            DesignSpec(
                plant="pendulum",
                uod={"x1": 1.0},
                u_max=np.array([1.0]),
                vertex_groups=((0, 1),),
            )
        )


def test_sample_weights_only_on_groups() -> None:
    r = 12
    groups = tuple((k, (k + 1) % r) for k in range(r))
    A = np.zeros((r, 2, 2))
    B = np.zeros((r, 2, 1))
    F = np.zeros((r, 1, 2))
    loop = ClosedLoop.for_vertices(A, B, F, np.ones(1), groups=groups)
    w = loop.sample_weights(4001, np.random.default_rng(3))
    assert w.shape == (4001, r)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    sets = [set(g) for g in groups]
    for row in w:
        sup = set(np.flatnonzero(row))
        assert any(sup <= s for s in sets)
    # half at a vertex, and every group is drawn
    assert np.sum(np.max(w, axis=1) == 1.0) >= 2000
    seen = {tuple(sorted(np.flatnonzero(row))) for row in w if np.max(row) < 1}
    assert len(seen) == r
    # without groups: the old behaviour (Dirichlet on all vertices)
    free = ClosedLoop.for_vertices(A, B, F, np.ones(1))
    assert np.all(free.sample_weights(10, np.random.default_rng(0)) >= 0)
    assert group_weights(r, groups, 0, np.random.default_rng(0)).shape == (0, r)


def test_needed_pairs_are_the_group_pairs() -> None:
    r = 12
    spec = rotation_family(r, planar=2, symmetry=None)
    syn = solve_da(spec, backend=ClarabelBackend())
    pairs, tag = needed_pairs(syn)
    assert len(pairs) == 3 * r and len(syn.data.pairs) == 3 * r
    assert tag == ""
    # a diagonal design whose B differ widens to the group pairs, never to r^2
    diag = dataclasses.replace(
        syn, data=dataclasses.replace(syn.data, pairs=tuple((i, i) for i in range(r)))
    )
    pairs, tag = needed_pairs(diag)
    assert len(pairs) == 3 * r
    assert "vertex group" in tag
