"""Switched LISA-GINA: Prop. 11.2.1 (one switch from a static to the LISA DA) and
Cor. 11.3.1 (controllers scheduled on time intervals), on the pendulum of Sec. 12.1."""

from __future__ import annotations

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.tracking.error import pendulum_error_model
from tsstudio.tracking.lisa_gina import (
    Controller,
    fixed_gain_da,
    pendulum_scenario,
    run_switched,
    settling_time,
)


@pytest.fixture(scope="module")
def setup():  # noqa: ANN201
    sc = pendulum_scenario()
    slow = fixed_gain_da(pendulum_error_model(), sc.F, sc.u_max, 0.1, "avoid")
    static = Controller("static", sc.F, slow, slow.eta0 * (1 - sc.rho) ** 2, "static")
    lisa = Controller("LISA", sc.F, sc.da, sc.eta_gina, "lisa")
    return sc, static, lisa


def test_prop_11_2_1_switches_once_into_the_lisa_da(setup) -> None:  # noqa: ANN001
    sc, static, lisa = setup
    tr = run_switched(sc, (static, lisa), "once")
    assert tr.failure == "" and tr.allocation == "switched-once"
    owner = tr.extras["controller"]
    k = int(np.argmax(owner == 1))  # first sample of the LISA controller
    assert k > 0 and np.all(owner[:k] == 0) and np.all(owner[k:] == 1)
    (t0, n0), (ts, n1) = tr.extras["switches"]
    assert (t0, n0, n1) == (0.0, "static", "LISA") and ts == pytest.approx(tr.t[k - 1])
    # (11.1): the switch happens when e enters E(P, eta(t)) of the LISA design,
    # not before; the limits switch with the controller
    V = np.einsum("ki,ij,kj->k", tr.e, lisa.da.P, tr.e)
    lvl = np.interp(tr.t, sc.t, lisa.eta)
    assert V[k - 1] <= lvl[k - 1] * (1 + 1e-9)
    assert np.all(V[: k - 1] > lvl[: k - 1])
    # the static share before, LISA's (10.4) share 12 V - |u_T| after
    np.testing.assert_allclose(tr.hi[:k, 0], 3.6)
    np.testing.assert_allclose(tr.hi[k:, 0], 12.0 - np.abs(tr.u_T[k:, 0]), atol=1e-3)
    assert np.all(np.abs(tr.u_e[:k]) <= 3.6 + 1e-9)
    after = np.arange(tr.t.size) >= k
    assert np.all(tr.V[after] <= tr.eta[after] * (1 + 1e-9))  # stays in the LISA DA
    assert settling_time(tr.t, tr.e[:, 1], 0.012) < sc.t_end


def test_cor_11_3_1_schedules_by_time(setup) -> None:  # noqa: ANN001
    sc, static, lisa = setup
    first = Controller("LISA", sc.F, sc.da, sc.eta_gina, "lisa", t_start=0.0)
    second = Controller("static", sc.F, static.da, static.eta, "static", t_start=10.0)
    tr = run_switched(sc, (first, second), "time")
    assert tr.failure == "" and tr.allocation == "switched-time"
    owner = tr.extras["controller"]
    assert np.all(owner[tr.t < 10.0] == 0) and np.all(owner[tr.t > 10.0] == 1)
    assert [s[0] for s in tr.extras["switches"]] == [0.0, pytest.approx(10.0)]
    np.testing.assert_allclose(tr.hi[tr.t > 10.0, 0], 3.6)
    assert np.all(np.diff(tr.t) > 0)


def test_bad_switching_input(setup) -> None:  # noqa: ANN001
    sc, static, lisa = setup
    with pytest.raises(SpecError, match="rule"):
        run_switched(sc, (static, lisa), "sometimes")
    with pytest.raises(SpecError, match="two"):
        run_switched(sc, (static,), "once")
    with pytest.raises(SpecError, match="t_start"):
        run_switched(sc, (static, lisa), "time")
