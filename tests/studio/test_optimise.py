"""The optimiser of waypoint velocities and piece times (issue 13, beyond the thesis).

Ballbot (12.11)/(12.12) with VCU damping: the optimised total is below Algorithm
8.2.1's and below the thesis's pattern search (43.25 s, Table 12.1), every
constraint (12.12) is kept on 6000 points per piece, the bounds (12.13) are kept,
and a run without a budget is deterministic.
"""

from __future__ import annotations

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.tracking.optimise import optimise, piece_time, velocity_bounds
from tsstudio.tracking.waypoints import (
    BALLBOT_WAYPOINTS,
    TABLE_12_1,
    _stationary_peak,
    algorithm_821,
    ballbot_plant,
    sample,
)


@pytest.fixture(scope="module")
def run():  # noqa: ANN201
    plant = ballbot_plant(d_rot=0.1)
    alg = algorithm_821(plant, BALLBOT_WAYPOINTS)
    res, info = optimise(plant, BALLBOT_WAYPOINTS, initial=alg, budget=None)
    return plant, alg, res, info


def _fine_peak(plant, result, per_piece):  # noqa: ANN001, ANN202
    _, x, u = sample(plant, result, per_piece=per_piece)
    C, lim = plant.constraint_matrix()
    return np.max(np.abs(C @ np.vstack([x, u])), axis=1) / lim


def test_total_beats_algorithm_and_pattern_search(run) -> None:  # noqa: ANN001
    plant, alg, res, info = run
    assert alg.total_time == pytest.approx(43.75)
    assert res.total_time < alg.total_time
    assert res.total_time <= TABLE_12_1["pattern_search"]["transition_time"]
    assert res.total_time == pytest.approx(42.42, abs=0.05)
    assert info.total == res.total_time
    assert info.stopped == "converged"


def test_same_structure_and_continuity(run) -> None:  # noqa: ANN001
    plant, alg, res, _ = run
    assert len(res.pieces) == len(alg.pieces) == 4
    t0 = 0.0
    for p, q in zip(res.pieces, alg.pieces, strict=True):
        assert p.t0 == pytest.approx(t0)
        assert len(p.coefficients) == len(q.coefficients) == 2
        assert p.coefficients[0].shape == q.coefficients[0].shape == (10,)
        t0 += p.duration
    assert res.total_time == pytest.approx(t0)
    np.testing.assert_array_equal(res.velocities[0], 0.0)
    np.testing.assert_array_equal(res.velocities[-1], 0.0)
    # pieces meet at the waypoints with the waypoint velocities
    for i, p in enumerate(res.pieces):
        np.testing.assert_array_equal(p.v_start, res.velocities[i])
        np.testing.assert_array_equal(p.v_end, res.velocities[i + 1])
    t, x, _ = sample(plant, res, per_piece=2000)
    ends = np.flatnonzero(np.diff(t) == 0.0)
    np.testing.assert_allclose(x[:, ends], x[:, ends + 1], atol=1e-9)
    np.testing.assert_allclose(x[[0, 4], 0], BALLBOT_WAYPOINTS[0], atol=1e-9)
    np.testing.assert_allclose(x[[0, 4], -1], BALLBOT_WAYPOINTS[-1], atol=1e-9)


@pytest.mark.parametrize("per_piece", [2000, 6000])
def test_every_constraint_kept_on_fine_grid(run, per_piece) -> None:  # noqa: ANN001
    plant, _, res, _ = run
    peak = _fine_peak(plant, res, per_piece)
    assert np.all(peak <= 1.0)
    assert np.max(peak) > 0.999  # the time is pushed to the limit, not to 95 %
    assert [c.name for c in plant.constraints] == list(res.constraint_names)


def test_bounds_12_13_and_clamp_kept(run) -> None:  # noqa: ANN001
    plant, alg, res, info = run
    V, V0 = res.velocities, alg.velocities
    assert np.all(info.lower - 1e-12 <= V)
    assert np.all(info.upper + 1e-12 >= V)
    assert np.all(np.abs(V[1:-1] - V0[1:-1]) <= 0.5 + 1e-12)
    # (12.13) literally: |V_ini| - 0.5 <= |V| <= |V_ini| + 0.5
    assert np.all(np.abs(V) <= np.abs(V0) + 0.5 + 1e-12)
    assert np.all(np.abs(V) >= np.abs(V0) - 0.5 - 1e-12)
    assert np.any(np.abs(V - V0) > 1e-3)  # the velocities did move
    for i in range(1, len(V) - 1):
        assert _stationary_peak(plant, V[i]) <= 0.9 + 1e-9


def test_velocity_bounds_box() -> None:
    V0 = np.array([[0.0, 0.0], [0.3, -1.0], [0.0, 0.0]])
    lo, hi = velocity_bounds(V0, 0.5)
    np.testing.assert_allclose(lo[1], [-0.2, -1.5])
    np.testing.assert_allclose(hi[1], [0.8, -0.5])
    np.testing.assert_array_equal(lo[[0, 2]], 0.0)
    np.testing.assert_array_equal(hi[[0, 2]], 0.0)


def test_deterministic(run) -> None:  # noqa: ANN001
    plant, alg, res, _ = run
    again, _ = optimise(plant, BALLBOT_WAYPOINTS, initial=alg, budget=None, seed=0)
    assert again.total_time == res.total_time
    np.testing.assert_array_equal(again.velocities, res.velocities)


def test_compass_deterministic_for_seed() -> None:
    plant = ballbot_plant(d_rot=0.1)
    alg = algorithm_821(plant, BALLBOT_WAYPOINTS)
    a, _ = optimise(
        plant, BALLBOT_WAYPOINTS, alg, budget=None, method="compass", seed=3
    )
    b, _ = optimise(
        plant, BALLBOT_WAYPOINTS, alg, budget=None, method="compass", seed=3
    )
    assert a.total_time == b.total_time < 43.25
    np.testing.assert_array_equal(a.velocities, b.velocities)
    assert np.all(_fine_peak(plant, a, 2000) <= 1.0)


def test_piece_time_boundary() -> None:
    """A rest-to-rest piece: the 1-D search lands on the constraint boundary."""
    plant = ballbot_plant(d_rot=0.1)
    z = np.zeros(2)
    g0, g1 = np.array([0.0, 0.0]), np.array([5.0, 0.0])
    T = piece_time(plant, g0, z, g1, z, hint=20.0, grid=2000)
    from tsstudio.tracking.optimise import _Timer

    tm = _Timer(plant, 2000)
    assert tm.peaks(g0, z, g1, z, np.array([T]))[0] <= 1.0
    assert tm.peaks(g0, z, g1, z, np.array([T * (1 - 1e-4)]))[0] > 1.0


def test_bad_input() -> None:
    plant = ballbot_plant(d_rot=0.1)
    with pytest.raises(SpecError, match="method"):
        optimise(plant, BALLBOT_WAYPOINTS, method="simplex")
    with pytest.raises(SpecError, match="budget"):
        optimise(plant, BALLBOT_WAYPOINTS, budget=-1.0)
    W = BALLBOT_WAYPOINTS.copy()
    W[2, 0] = np.nan
    with pytest.raises(SpecError, match=r"waypoints\[2\]\[0\]"):
        optimise(plant, W)


def test_from_per_component_reading() -> None:
    """From the per-component reading's 46.25 s the optimiser also beats 43.25 s."""
    plant = ballbot_plant(d_rot=0.1)
    alg = algorithm_821(plant, BALLBOT_WAYPOINTS, auxiliary="per-component")
    assert alg.total_time == pytest.approx(46.25)
    res, info = optimise(plant, BALLBOT_WAYPOINTS, initial=alg, budget=None)
    assert res.total_time <= TABLE_12_1["pattern_search"]["transition_time"]
    assert res.total_time == pytest.approx(42.42, abs=0.05)
    assert np.all(_fine_peak(plant, res, 2000) <= 1.0)
    assert np.all(np.abs(res.velocities - alg.velocities) <= 0.5 + 1e-12)
