"""Algorithm 8.2.1 on the Ballbot waypoints (12.11) with the constraints (12.12).

O7 (total 44.93 s within +-5 % with VCU damping), O8 (Table 12.1 arithmetic),
every constraint kept on a fine grid, the PCU-damping total, and bad input.
"""

from __future__ import annotations

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.tracking.waypoints import (
    BALLBOT_WAYPOINTS,
    TABLE_12_1,
    algorithm_821,
    ballbot_plant,
    replan,
    sample,
    state_at,
)


@pytest.fixture(scope="module")
def vcu():  # noqa: ANN201
    plant = ballbot_plant(d_rot=0.1)
    return plant, algorithm_821(plant, BALLBOT_WAYPOINTS)


def _fine_peak(plant, result):  # noqa: ANN001, ANN202
    _, x, u = sample(plant, result, per_piece=6000)
    C, lim = plant.constraint_matrix()
    return np.max(np.abs(C @ np.vstack([x, u])), axis=1) / lim


def test_o7_total_time_vcu_damping(vcu) -> None:  # noqa: ANN001
    plant, r = vcu
    assert len(r.pieces) == 4  # the final piece the printed algorithm omits is there
    assert r.total_time == pytest.approx(44.93, rel=0.05)
    # bisection from t(1) = 20 s: every duration is a multiple of 20 / 2^k
    for p in r.pieces:
        assert (p.duration * 2**12 / 20.0) == pytest.approx(
            round(p.duration * 2**12 / 20.0)
        )
    assert sum(p.duration for p in r.pieces) == pytest.approx(r.total_time)
    np.testing.assert_allclose(r.velocities[[0, -1]], 0.0)
    # waypoint 2 reverses y (4 -> 10 -> 5): its y velocity is forced to zero
    assert r.velocities[2, 1] == 0.0 and r.velocities[2, 0] > 0.0


def test_every_constraint_kept_on_a_fine_grid(vcu) -> None:  # noqa: ANN001
    plant, r = vcu
    peak = _fine_peak(plant, r)
    assert np.all(peak <= 1.0 + 1e-9), dict(zip(r.constraint_names, peak, strict=True))
    assert np.max(peak) > 0.95  # the bisection stops near the limit
    np.testing.assert_allclose(peak, r.peak, atol=2e-3)


def test_trajectory_passes_the_waypoints(vcu) -> None:  # noqa: ANN001
    plant, r = vcu
    t, x, _ = sample(plant, r, per_piece=50)
    ix, iy = plant.state_names.index("x"), plant.state_names.index("y")
    ends = [0] + [50 * (k + 1) - 1 for k in range(len(r.pieces))]
    np.testing.assert_allclose(x[ix, ends], BALLBOT_WAYPOINTS[:, 0], atol=1e-9)
    np.testing.assert_allclose(x[iy, ends], BALLBOT_WAYPOINTS[:, 1], atol=1e-9)
    # rest at both ends, stationary (zero-acceleration) passage at the waypoints
    ixd = plant.state_names.index("x_dot")
    assert x[ixd, 0] == pytest.approx(0.0, abs=1e-12)
    assert x[ixd, -1] == pytest.approx(0.0, abs=1e-12)


def test_stationary_waypoint_inputs_are_clamped(vcu) -> None:  # noqa: ANN001
    """docs/decisions.md §11: at most 90 % of each limit in the stationary motion."""
    plant, r = vcu
    from tsstudio.tracking.waypoints import _stationary_peak

    for i in range(1, len(r.pieces)):
        assert _stationary_peak(plant, r.velocities[i]) <= 0.9 + 1e-12


def test_pcu_damping_is_much_slower() -> None:
    """(C.4) damping (d_rot = 0.8): total 71.875 s (regression; the digest: 72-79 s)."""
    plant = ballbot_plant(d_rot=0.8)
    r = algorithm_821(plant, BALLBOT_WAYPOINTS)
    assert r.total_time == pytest.approx(71.875, abs=1.0)
    assert np.all(_fine_peak(plant, r) <= 1.0 + 1e-9)


def test_o8_table_12_1_arithmetic() -> None:
    a, p = TABLE_12_1["algorithm_821"], TABLE_12_1["pattern_search"]
    assert round(a["transition_time"] - p["transition_time"], 2) == 1.68
    assert round(p["computation_time"] / a["computation_time"], 1) == 368.3


def test_bad_waypoints_name_the_field() -> None:
    plant = ballbot_plant()
    W = BALLBOT_WAYPOINTS.copy()
    W[2, 1] = np.nan
    with pytest.raises(SpecError, match=r"waypoints\[2\]\[1\]"):
        algorithm_821(plant, W)
    W = np.insert(BALLBOT_WAYPOINTS, 3, BALLBOT_WAYPOINTS[2], axis=0)
    with pytest.raises(SpecError, match=r"waypoints\[3\].*equal"):
        algorithm_821(plant, W)
    with pytest.raises(SpecError, match="waypoints: need at least 2 waypoints of 2 "):
        algorithm_821(plant, BALLBOT_WAYPOINTS[:, :1])
    with pytest.raises(SpecError, match="of 2 coordinates, got 1$"):
        algorithm_821(plant, BALLBOT_WAYPOINTS[:1])


def test_unreachable_constraint_names_it() -> None:
    plant = ballbot_plant(tilt_limit=1e-9)
    with pytest.raises(SpecError, match=r"constraints\['(alpha|beta)'\].*unreachable"):
        algorithm_821(plant, BALLBOT_WAYPOINTS)
    with pytest.raises(SpecError, match=r"constraints\['u1'\].*> 0"):
        ballbot_plant(u_limit=0.0)


def test_replan_from_rest_at_the_start_is_the_plan(vcu) -> None:  # noqa: ANN001
    plant, r = vcu
    x0 = np.zeros(plant.n_states)
    x0[plant.state_names.index("x")], x0[plant.state_names.index("y")] = -2.0, 0.0
    again = replan(plant, x0, np.zeros(3), BALLBOT_WAYPOINTS[1:])
    assert again.total_time == pytest.approx(r.total_time, abs=1e-9)
    np.testing.assert_allclose(again.velocities, r.velocities, atol=1e-9)


def test_replan_mid_piece_from_the_current_state(vcu) -> None:  # noqa: ANN001
    """Pitfall 6: re-run from the current state for the remaining waypoints."""
    plant, r = vcu
    t_now = r.pieces[1].t0 + 0.4 * r.pieces[1].duration
    x, u = state_at(plant, r, t_now)
    new = replan(plant, x[:, 0], u[:, 0], BALLBOT_WAYPOINTS[2:])
    x1, u1 = state_at(plant, new, 0.0)
    np.testing.assert_allclose(x1[:, 0], x[:, 0], atol=1e-9)  # starts where it is
    np.testing.assert_allclose(u1[:, 0], u[:, 0], atol=1e-9)  # and with its input
    assert len(new.pieces) == 3
    assert np.all(_fine_peak(plant, new) <= 1.0 + 1e-9)
    t, xs, _ = sample(plant, new, per_piece=50)
    ix, iy = plant.state_names.index("x"), plant.state_names.index("y")
    ends = [50 * (k + 1) - 1 for k in range(3)]
    np.testing.assert_allclose(xs[ix, ends], BALLBOT_WAYPOINTS[2:, 0], atol=1e-9)
    np.testing.assert_allclose(xs[iy, ends], BALLBOT_WAYPOINTS[2:, 1], atol=1e-9)
    # not asserted: the replanned time (42.5 s from t = 14 s) is longer than what
    # is left of the plan (29.75 s); the first piece stops at the bisection's 20 s
    # (peak already in [0.95, 1]); see docs/decisions.md §11.x item 10
    assert new.velocities[-1].tolist() == [0.0, 0.0]


def test_replan_bad_state_names_the_field() -> None:
    plant = ballbot_plant()
    with pytest.raises(SpecError, match=r"start\.x"):
        replan(plant, np.zeros(3), np.zeros(3), BALLBOT_WAYPOINTS[1:])
    with pytest.raises(SpecError, match=r"start\.u"):
        replan(plant, np.zeros(8), np.full(3, np.nan), BALLBOT_WAYPOINTS[1:])


def test_rho_split_of_every_limit() -> None:
    """(2.50)/(2.51): rho = 0.7 of 8 V for the trajectory, 2.4 V for the error loop."""
    from tsstudio.tracking.waypoints import split_limits

    plant = ballbot_plant(d_rot=0.1)
    traj, err = split_limits(plant, 0.7)
    lim = {c.name: c.limit for c in traj.constraints}
    assert lim["u1"] == pytest.approx(5.6) and err["u1"] == pytest.approx(2.4)
    assert lim["beta"] == pytest.approx(0.7 * np.deg2rad(10.0))
    r = algorithm_821(traj, BALLBOT_WAYPOINTS)
    assert np.all(_fine_peak(traj, r) <= 1.0 + 1e-9)
    assert r.total_time > 43.75  # tighter limits, longer trajectory
    with pytest.raises(SpecError, match="rho"):
        split_limits(plant, 1.0)


@pytest.mark.parametrize(
    ("d_rot", "auxiliary", "total"),
    [
        (0.1, "joint", 43.75),
        (0.1, "per-component", 46.25),
        (0.8, "joint", 71.875),
        (0.8, "per-component", 77.5),
    ],
)
def test_o7_both_auxiliary_readings_bracket_the_thesis(
    d_rot: float, auxiliary: str, total: float
) -> None:
    """methods-tracking §2.2 [R]: VCU 43.75-46.25 s brackets 44.93 s; PCU 72-79 s.

    The totals are sums of multiples of 20/2^k (bisection), regression values.
    """
    plant = ballbot_plant(d_rot=d_rot)
    r = algorithm_821(plant, BALLBOT_WAYPOINTS, auxiliary=auxiliary)
    assert r.total_time == pytest.approx(total, abs=1e-6)
    assert np.all(_fine_peak(plant, r) <= 1.0 + 1e-9)
    if d_rot == 0.1:
        assert r.total_time == pytest.approx(
            TABLE_12_1["algorithm_821"]["transition_time"], rel=0.05
        )
