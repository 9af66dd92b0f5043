"""The Ballbot's motion control (Sec. 7.2): unit designs and the five-set-point run."""

from __future__ import annotations

import control
import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.plants import ballbot as bb
from tsstudio.setpoint import ballbot as sb

THESIS_LAST_LEG = {"ts": 16.2, "linear": 21.1}
"""Sec. 7.2.4: x_d,4* -> x_d,5* took 65 - 48.8 s (T-S) and 68 - 46.9 s (linear)."""


@pytest.fixture(scope="module")
def designs() -> dict[str, sb.BallbotDesign]:
    return {v: sb.design_units(v) for v in sb.VARIANTS}


@pytest.fixture(scope="module")
def runs(designs) -> dict[tuple[str, bool], sb.BallbotTrace]:
    return {
        (v, g): sb.run_ballbot(designs[v], gina=g)
        for v in sb.VARIANTS
        for g in (True, False)
    }


def test_ts_gains_are_each_models_lqr():
    """F_i = F_0 R(gamma_i)^T is the LQR (7.31)/(7.32) of model i itself."""
    for unit, pairs, Qw, Rw in (
        ("pcu", bb.PCU_PAIRS, sb.PCU_LQR_Q, sb.PCU_LQR_R),
        ("vcu", bb.VCU_PAIRS, sb.VCU_LQR_Q, sb.VCU_LQR_R),
    ):
        spec = sb.unit_spec(unit, "ts")
        assert spec.vertices_B.shape[0] == 360 and len(spec.vertex_groups) == 360
        for i in (0, 37, 271):
            K, _, _ = control.lqr(spec.vertices_A[i], spec.vertices_B[i], Qw, Rw)
            F = np.asarray(spec.gains)[i]
            assert np.max(np.abs(F + np.asarray(K))) <= 1e-7 * np.max(np.abs(K))
        n = spec.vertices_A.shape[1]
        R1 = bb.rotation(np.pi / 180, pairs, n)
        assert np.allclose(spec.vertices_B[1], R1 @ spec.vertices_B[0], atol=1e-13)


def test_unit_designs_are_certified(designs):
    """Both variants' PCU and VCU: DAs avoiding saturation, proven (Prop. 3.2.1);
    the 360-model problem solved on one orbit and re-checked on all 1080 pairs."""
    for v, d in designs.items():
        for unit in (d.pcu, d.vcu):
            ver = unit.verification
            assert ver.verdict == "certified", (v, ver.summary())
            assert ver.mc_violations == 0 and ver.vdot_ok
            assert unit.level.eta0 == pytest.approx(1.0)
    for unit in (designs["ts"].pcu, designs["ts"].vcu):
        assert unit.solver.lmi_count == 6 and unit.solver.reduced_from == 2160
        assert unit.verification.lmi_checked == 2160  # 1080 pairs + 360 x 3 boxes
    assert designs["linear"].u_max == 9.75
    assert designs["ts"].u_max == pytest.approx(11.3)
    # the Lyapunov LMIs are homogeneous in Q: the input boxes set the scale, so the
    # T-S DA (11.3 V) is larger than the linear one (9.75 V) in every unit
    for unit in ("pcu", "vcu"):
        d_ts, d_lin = getattr(designs["ts"], unit), getattr(designs["linear"], unit)
        assert d_ts.det_Q > 4.0 * d_lin.det_Q


@pytest.mark.parametrize("variant", sb.VARIANTS)
def test_five_set_points_reached_inside_the_limits(runs, variant):
    tr = runs[(variant, True)]
    assert not tr.fell
    # x_d,2* is superseded by x_d,3* (same position, yaw pi/2) while driving;
    # every other set point is reached
    assert np.all(np.isfinite(tr.reached[2:])) and np.all(np.isfinite(tr.activated))
    assert tr.superseded.tolist() == [False, True, False, False, False]
    assert tr.activated[2] == pytest.approx(tr.activated[1] + 4.0, abs=0.011)
    for k in (2, 3, 4):
        sp = tr.set_points[k]
        i = int(np.searchsorted(tr.t, tr.reached[k]))
        assert np.hypot(tr.x[i, 0] - sp.x, tr.x[i, 1] - sp.y) <= 0.05
        assert abs(np.angle(np.exp(1j * (tr.x[i, 4] - sp.gamma)))) <= 0.05
    # every motor voltage within 12 V, and nothing was clipped: the units never
    # asked for more than s_u_max plus the yaw unit's 0.7 V
    assert np.max(np.abs(tr.u)) <= 12.0
    assert np.max(np.abs(tr.u_demand)) <= 12.0
    assert np.max(np.abs(tr.u_demand)) > 0.8 * 12.0  # the limits are used
    # the DA of the active unit is never left (V <= eta at every sample)
    assert tr.in_da.all()
    # every unit is active at some time, in the order VCU -> braking -> PCU
    assert set(np.unique(tr.unit)) == {0, 1, 2}
    seq = [u for k, u in enumerate(tr.unit) if k == 0 or u != tr.unit[k - 1]]
    assert seq[:4] == [2, 0, 1, 2]


def test_ts_is_faster_on_the_last_leg(runs):
    """Sec. 7.2.4: the T-S variant reaches x_d,5* sooner than the linear one,
    16.2 s against 21.1 s (read off Figs. 7.10/7.11), each within +-30 %.

    The thesis names no band; the leg is measured as the position's 2 %
    settling time (``settling_time``). The stricter reaching rule (5 cm, PCU
    c = 1), which activates the next set point, comes later in both variants:
    the PCU's slow final approach (docs/decisions.md §9.1 item 12)."""
    on = {v: runs[(v, True)] for v in sb.VARIANTS}
    settled = {v: tr.settling_time(4) for v, tr in on.items()}
    reached = {v: tr.leg_time(4) for v, tr in on.items()}
    assert settled["ts"] < settled["linear"] and reached["ts"] < reached["linear"]
    for v in sb.VARIANTS:
        thesis = THESIS_LAST_LEG[v]
        assert 0.7 * thesis <= settled[v] <= 1.3 * thesis, (v, settled[v])
        assert settled[v] < reached[v]
        # from the settling time on the position stays within 2 % of the leg
        tr = on[v]
        sp, a = tr.set_points[4], tr.activated[4]
        i0 = int(np.searchsorted(tr.t, a - 1e-9))
        dist = np.hypot(sp.x - tr.x[:, 0], sp.y - tr.x[:, 1])
        late = tr.t >= a + settled[v] - 1e-9
        assert np.all(dist[late] <= 0.02 * dist[i0])
        assert dist[int(np.searchsorted(tr.t, a + settled[v] - 1e-9)) - 1] > (
            0.02 * dist[i0]
        )
    # higher voltages in the T-S run (Figs. 7.10(d)/7.11(d))
    assert np.max(np.abs(on["ts"].u)) > np.max(np.abs(on["linear"].u))


def test_settling_time_reads_the_band_off_the_trace(runs):
    """The band's edge cases: a yaw-only leg has no settling time, a leg cut by
    the next activation before it settles has none, a wider band settles
    sooner, and a band outside (0, 1) is refused with the field named."""
    tr = runs[("ts", True)]
    assert np.isnan(tr.settling_time(3))  # yaw on the spot: not a position leg
    assert np.isnan(tr.settling_time(1))  # x_d,2* superseded while driving
    assert tr.settling_time(4, band=0.05) < tr.settling_time(4)
    assert 0 < tr.settling_time(2) < tr.leg_time(2)
    with pytest.raises(SpecError, match="settling band"):
        tr.settling_time(4, band=1.5)
    with pytest.raises(SpecError, match="set point index 9"):
        tr.settling_time(9)


@pytest.mark.parametrize("variant", sb.VARIANTS)
def test_without_gina_the_guarantees_fail(runs, variant):
    """GINA off: each unit gets its desired set point at once. The units then
    over-saturate (demand > 12 V, clipped by the motors) and the state leaves
    the DA of the active unit; with GINA neither happens."""
    off, on = runs[(variant, False)], runs[(variant, True)]
    assert np.max(np.abs(off.u_demand)) > 12.0 >= np.max(np.abs(on.u_demand))
    assert np.max(off.V / off.eta) > 10.0
    assert not off.in_da.all() and on.in_da.all()


def test_bad_input_names_the_field(designs):
    with pytest.raises(SpecError, match="set point x"):
        sb.SetPoint(float("nan"), 0.0)
    with pytest.raises(SpecError, match="after"):
        sb.SetPoint(0.0, 0.0, after=-1.0)
    with pytest.raises(SpecError, match="switch_value"):
        sb.BallbotSettings(switch_value=2.0)
    with pytest.raises(SpecError, match="variant"):
        sb.design_units("nonlinear")
    with pytest.raises(SpecError, match="set_points"):
        sb.run_ballbot(designs["linear"], [sb.SetPoint(0.0, 0.0)])
    with pytest.raises(SpecError, match="x0"):
        sb.run_ballbot(designs["linear"], x0=np.zeros(8))


def test_the_public_api_keeps_the_groups_and_the_symmetry():
    """``tsstudio.synthesize`` validates a spec through its JSON form, which has
    no vertex groups or symmetry: both must survive (else all r^2 pairs)."""
    import tsstudio as ts

    spec = sb.unit_spec("vcu", "ts", models=12, mc_runs=20, samples=2000)
    d = ts.synthesize(spec)
    assert d.solver.reduced_from == 2 * 3 * 12 and d.solver.lmi_count == 6
    assert d.verification.lmi_checked == 3 * 12 + 3 * 12


@pytest.mark.parametrize("ahead", [0.1, -0.2])
def test_a_near_set_point_while_driving_brakes_first(designs, ahead):
    """A set point within varpi_b activated while the VCU drives: brake
    (Cor. 6.4.2) and let (7.19) hand over to the PCU, never a jump into a PCU
    whose reference is not valid (review of issue 12: V/eta 4.5, 14.1 V)."""
    d = designs["linear"]
    go = (sb.SetPoint(0.0, 0.0), sb.SetPoint(5.0, 0.0))
    x3 = sb.run_ballbot(d, go, t_end=3.0).x[-1, 0]
    tr = sb.run_ballbot(d, (*go, sb.SetPoint(x3 + ahead, 0.0, after=3.0)), t_end=40)
    assert tr.in_da.all() and np.max(np.abs(tr.u_demand)) <= 12.0
    assert np.isfinite(tr.reached[2]) and not tr.fell
    k = int(np.searchsorted(tr.t, tr.activated[2]))
    assert tr.unit[k] == 1  # braking at once
    assert (tr.activated[2], "braking (Cor. 6.4.2)") in tr.events


def test_yaw_errors_take_the_short_way():
    d = sb.design_units("linear")
    sps = (sb.SetPoint(0.0, 0.0, np.pi - 0.05), sb.SetPoint(0.0, 0.0, -np.pi + 0.05))
    tr = sb.run_ballbot(d, sps, t_end=30)
    assert np.isfinite(tr.reached[1])
    assert np.ptp(tr.x[:, 4]) < 0.2  # through pi, not the long way round


def test_one_damping_for_the_whole_run(designs):
    """Robustness of the reconstruction's simulated robot (docs/decisions.md
    §9.1): with d_rot = 0.1 N m s whatever unit acts, both variants still reach
    every set point inside the active unit's DA, the T-S one first; with the
    PCU's 0.8 N m s during the VCU legs the VCU's stationary inputs (computed for
    0.1) fall short and the robot falls."""
    legs = {}
    for v, d in designs.items():
        st = sb.BallbotSettings(plant_d_rot=0.1)
        tr = sb.run_ballbot(sb.BallbotDesign(v, d.pcu, d.vcu, st))
        assert not tr.fell and tr.in_da.all() and np.all(np.isfinite(tr.reached[2:]))
        assert np.max(np.abs(tr.u_demand)) <= 12.0
        legs[v] = tr.leg_time(4)
    assert legs["ts"] < legs["linear"]
    d = designs["ts"]
    st = sb.BallbotSettings(plant_d_rot=0.8)
    assert sb.run_ballbot(sb.BallbotDesign("ts", d.pcu, d.vcu, st)).fell


def test_the_ts_units_hold_on_the_rotated_plant_too(designs):
    """The certificate is for the LO model (a chord between neighbours); the
    blended gain on the rotated model R(gamma) B keeps V' < 0 too, sampled over
    two models' spacing (P's rotation invariance covers every yaw)."""
    for unit in ("pcu", "vcu"):
        margin = sb.rotated_plant_margin(getattr(designs["ts"], unit), unit)
        assert margin > 5e-4, (unit, margin)
