"""VTOL evasive trajectory (Sec. 12.3): oracle O5, parametrisation against (12.14)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tsstudio.errors import SpecError
from tsstudio.plants.vtol import VtolParams, augmented_field
from tsstudio.tracking.vtol import VtolLimits, evaluate, evasive_trajectory


@pytest.fixture(scope="module")
def traj():  # noqa: ANN201
    return evasive_trajectory()


def test_o5_bisection_lands_on_10_s(traj) -> None:  # noqa: ANN001
    assert traj.t_e == pytest.approx(10.0, abs=0.05)
    assert traj.evaluations == 2  # t(1) = 20 s kept, t(2) = 10 s in the band: one step
    assert traj.peaks["v1"] == pytest.approx(14.97, abs=0.05)
    assert traj.peaks["v1_dot"] <= 5.0 and traj.peaks["v2_dot"] <= 5.0
    assert traj.peaks["v1_dot"] == pytest.approx(4.51, abs=0.05)
    assert traj.peaks["v2_dot"] == pytest.approx(4.05, abs=0.05)
    assert traj.peaks["theta"] == pytest.approx(0.854, abs=0.005)
    assert traj.peaks["u2"] == pytest.approx(1.01, abs=0.01)
    assert 0.95 <= float(np.max(traj.ratios)) <= 1.0
    # every limit kept, also on a 5x finer grid
    fine = evaluate(traj.coefficients, traj.t_e, 10001)
    assert np.max(np.abs(fine["v"][0])) <= 15.0 and np.max(np.abs(fine["v"][1])) <= 15.0
    assert np.max(np.abs(fine["v_dot"])) <= 30.0


def test_rest_to_rest_at_the_waypoints(traj) -> None:  # noqa: ANN001
    np.testing.assert_allclose(traj.x_T[:, 0], [100, 0, 100, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(traj.x_T[:, -1], [200, 0, 100, 0, 0, 0], atol=1e-8)
    np.testing.assert_allclose(traj.u_T[:, [0, -1]], [[9.81, 9.81], [0, 0]], atol=1e-9)
    np.testing.assert_allclose(traj.v_T[:, [0, -1]], [[9.81, 9.81], [0, 0]], atol=1e-9)
    assert traj.coefficients.shape == (2, 12)  # degree 11 (C12-3)
    # y_f1 = 100 + 100 s(tau), s = -tau^6 (252 tau^5 - 1386 tau^4 + ... - 462)
    s_poly = [0, 0, 0, 0, 0, 0, 462, -1980, 3465, -3080, 1386, -252]
    np.testing.assert_allclose(
        traj.coefficients[0], 100 * np.r_[1, s_poly[1:]], atol=1e-7
    )
    np.testing.assert_allclose(
        traj.coefficients[1], np.r_[100.5, np.zeros(11)], atol=1e-9
    )


def test_open_loop_integration_follows_x_T(traj) -> None:  # noqa: ANN001
    p = VtolParams()
    coef, te = traj.coefficients, traj.t_e

    def rhs(t: float, xh: np.ndarray) -> np.ndarray:
        v = evaluate(coef, te, np.array([min(t, te)]), p)["v"][:, 0]
        return augmented_field(xh, v, p)

    x0 = np.r_[traj.x_T[:, 0], traj.u_T[:, 0]]
    t = np.linspace(0.0, te, 201)
    sol = solve_ivp(
        rhs, (0.0, te), x0, t_eval=t, rtol=1e-11, atol=1e-11, method="DOP853"
    )
    assert sol.success
    ref = evaluate(coef, te, t, p)
    want = np.vstack([ref["x"], ref["u"]])
    scale = np.maximum(np.max(np.abs(want), axis=1), 1.0)
    err = np.max(np.abs(sol.y - want), axis=1) / scale
    assert np.all(err < 1e-4), err


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"gamma0": (np.nan, 100.0)}, "gamma0"),
        ({"gamma1": (200.0, np.inf)}, "gamma1"),
        ({"gamma1": (100.0, 100.0)}, "gamma1"),
        ({"T0": 0.0}, "T0"),
    ],
)
def test_bad_input_names_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(SpecError, match=field):
        evasive_trajectory(**kwargs)


@pytest.mark.parametrize("field", ["v1", "v2", "v1_dot", "v2_dot"])
def test_bad_limit_names_the_field(field: str) -> None:
    with pytest.raises(SpecError, match=f"limits.{field}"):
        VtolLimits(**{field: 0.0})
    with pytest.raises(SpecError, match=f"limits.{field}"):
        VtolLimits(**{field: -1.0})


def test_unreachable_limit_is_named() -> None:
    # |v1| <= 9 is below the hover thrust g = 9.81: no duration keeps it
    with pytest.raises(SpecError, match="v1"):
        evasive_trajectory(limits=VtolLimits(v1=9.0))


def test_json_has_the_cli_keys(traj) -> None:  # noqa: ANN001
    obj = json.loads(json.dumps(traj.to_json()))
    assert obj["total_time"] == pytest.approx(10.0)
    assert np.shape(obj["x_T"]) == (traj.t.size, 6)
    assert np.shape(obj["flat_outputs"]["derivatives"]) == (2, 7, traj.t.size)
    np.testing.assert_allclose(obj["waypoints"], [[100, 100], [200, 100]], atol=1e-8)
    assert obj["state_names"][4] == "theta"
