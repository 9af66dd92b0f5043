"""The Ballbot tracking its waypoint trajectory (issue 14 Must-show): LISA-GINA
on ``ballbot/waypoints`` with every motor voltage within 12 V."""

from __future__ import annotations

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.tracking.lisa_gina import ballbot_scenario, settling_time


@pytest.fixture(scope="module")
def scenario():  # noqa: ANN201
    return ballbot_scenario()


@pytest.fixture(scope="module")
def runs(scenario):  # noqa: ANN001, ANN201
    return {a: scenario.run(allocation=a) for a in ("lisa", "static")}


def _position_error(tr) -> np.ndarray:  # noqa: ANN001
    i, j = tr.state_names.index("x"), tr.state_names.index("y")
    return np.hypot(tr.e[:, i], tr.e[:, j])


def test_scenario_is_the_waypoint_trajectory(scenario) -> None:  # noqa: ANN001
    assert scenario.t[-1] == pytest.approx(43.75)  # Algorithm 8.2.1, VCU damping
    assert np.max(np.abs(scenario.u_T)) <= 8.0  # (12.12): (2/3) u_max
    assert scenario.alpha_L > 0.5
    # decay strictly above alpha_L (Thm 11.2.1), poles faster than that
    assert scenario.da.alpha == pytest.approx(1.5 * scenario.alpha_L)
    assert scenario.da.alpha > scenario.alpha_L
    # the level law (A.16): eta0(t) = eta0 min_k ((12 - |u_k,T|)/12)^2
    share = np.min((12.0 - np.abs(scenario.u_T)) / 12.0, axis=1)
    np.testing.assert_allclose(scenario.eta_t, scenario.da.eta0 * share**2, rtol=1e-9)


def test_tracked_within_12_volts(runs) -> None:  # noqa: ANN001
    tr = runs["lisa"]
    assert tr.failure == ""
    # every RK4 step: the demand never exceeded LISA's share 12 V - |u_T|, so
    # u_T + u_e stayed within 12 V without the clip
    assert np.all(tr.peaks["u_e_clip"] == 0.0)
    assert np.max(np.abs(tr.u_T + tr.u_e_demand)) <= 12.0
    # 0.5 m off in x and y at the start: outside the DA, so GINA acts first
    pos = _position_error(tr)
    assert pos[0] == pytest.approx(np.hypot(0.5, 0.5))
    assert tr.c[0] < 1.0 and 0.0 < tr.c_one_time() < 5.0
    # once c = 1 the error stays in the breathing DA E(P, eta0(t))
    after = tr.t >= tr.c_one_time()
    assert np.all(tr.V[after] <= tr.eta[after] * (1 + 1e-6))
    # and the trajectory is tracked: the error is gone long before the end
    assert settling_time(tr.t, pos, 0.01) < 10.0
    assert np.max(pos[tr.t > 10.0]) < 1e-3


def test_lisa_beats_the_static_allocation(runs) -> None:  # noqa: ANN001
    lisa, static = runs["lisa"], runs["static"]
    t_lisa = settling_time(lisa.t, _position_error(lisa), 0.01)
    t_static = settling_time(static.t, _position_error(static), 0.01)
    assert t_lisa < 0.8 * t_static
    assert lisa.c_one_time() < static.c_one_time()
    assert np.all(static.peaks["u_e_clip"] == 0.0)


def test_bad_factors_name_the_field() -> None:
    with pytest.raises(SpecError, match="decay_factor"):
        ballbot_scenario(decay_factor=1.0)
    with pytest.raises(SpecError, match="shift_factor"):
        ballbot_scenario(decay_factor=1.5, shift_factor=1.2)
