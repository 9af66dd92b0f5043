"""Pendulum experiment III (Sec. 7.1.2, Fig. 7.4, Table 7.1): switched design and run.

One synthesis (three Lyapunov functions, each member verified, the joint
check) and two runs (smoothing on / off) in module fixtures.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.lmi.common import common_problem
from tsstudio.lmi.setpoint import da_problem
from tsstudio.setpoint.exp3 import (
    EXP3,
    EXP3_SCHEDULE,
    MODES,
    TABLE_D1,
    lyapunov_check,
    rule_base,
    run_exp3,
    switch_jumps,
)
from tsstudio.synthesis.switched import (
    SwitchedSpec,
    integrator_plant,
    synthesize_switched,
)

TRACK_TOL = 2e-3
"""|x - x_d*| at the end of each constant set point (m)."""
RAMP_TOL = 5e-3
"""|x - x_d*| on the ramp after its first 2 s (m)."""


@pytest.fixture(scope="module")
def design():
    return synthesize_switched(EXP3.spec)


@pytest.fixture(scope="module")
def runs(design):
    smooth = run_exp3(design, EXP3.scenario)
    hard = run_exp3(design, dataclasses.replace(EXP3.scenario, smoothing=None))
    return {"smooth": smooth, "hard": hard}


def test_controllers_of_table_7_1(design):
    F = design.gains
    assert len(F) == 4 and all(f.shape == (16, 1, 6) for f in F)
    # controllers 1-3 ignore the integrator; controller 4 uses it
    for f in F[:3]:
        assert np.all(f[:, :, 4] == 0)
    assert np.all(np.abs(F[3][:, 0, 4]) > 1.0)
    # the actuator column is zero (padding of (7.4)); exp-1's LQR gain at vertex 1
    assert all(np.all(f[:, :, 5] == 0) for f in F)
    assert F[0][0, 0, :4] == pytest.approx([-177.49, 84.36, 98.23, -26.25], abs=0.02)


def test_each_lyapunov_function_is_common_and_verified(design):
    names = [lv.name for lv in design.lyapunov]
    assert names == ["V1", "V2", "V3"]
    members = [lv.controllers for lv in design.lyapunov]
    assert members == [(0, 1), (1, 2), (3, 0)]
    for lv in design.lyapunov:
        assert len(lv.designs) == 2
        for d in lv.designs:
            assert np.array_equal(d.P, lv.P)  # one P for both members
            assert d.verification is not None
            assert d.verification.verdict == "certified", d.verification.reasons
            assert d.verification.mc_violations == 0
        assert lv.verdict == "certified"
        assert np.all(np.linalg.eigvalsh(lv.P) > 0)
    assert design.lyapunov[2].P.shape == (6, 6)  # on x_check
    assert design.verdict == "certified"


def test_no_common_p_for_all_four(design):
    j = design.joint
    assert j is not None and j.status == "infeasible", j.message
    assert "certificate checked" in j.message
    assert j.certificate.startswith("b^T z = -1")


def test_common_problem_keeps_auxiliary_gains_apart(design):
    syn = [d.synthesis for d in design.lyapunov[0].designs]
    prob = common_problem([s.data for s in syn], syn[0].W)
    names = {v.name for v in prob.variables}
    assert "Q" in names
    assert {"c0.H0", "c1.H0", "c0.J0", "c1.J0"} <= names
    # every block of both controllers' own problems, once
    own = [da_problem(s.data, syn[0].W) for s in syn]
    assert len(prob.blocks) == sum(len(p.blocks) for p in own)
    assert len(prob.variables) == 1 + sum(len(p.variables) - 1 for p in own)


def test_integrator_plant_and_spec_errors():
    from tsstudio.plants.registry import get_plant

    p = integrator_plant(get_plant("pendulum"), 1, leak=2.0)
    x = np.array([[0.0, 0.3, 0.0, 0.0, 0.5]])
    assert p.vector_field(x, np.zeros((1, 1)))[0, 4] == pytest.approx(0.3 - 1.0)
    with pytest.raises(SpecError, match="leak"):
        dataclasses.replace(EXP3.spec, leak=0.0)
    with pytest.raises(SpecError, match="index 7"):
        SwitchedSpec(
            EXP3.spec.base,
            EXP3.spec.controllers,
            (dataclasses.replace(EXP3.spec.lyapunov[0], controllers=(0, 7)),),
        )


def test_rule_base_rebuilt_from_table_d1():
    rb = rule_base()
    assert rb.modes == MODES
    assert "reconstruction" in rb.note
    assert len(rb.rules) == 5 * 12
    # rule (D.1): Sigma1 with [S, S, M] -> Sigma2
    assert rb.conclusion("Sigma1", ("S", "S", "M")) == "Sigma2"
    # Sigma1 -> Sigma3 passes through Sigma2: no rule from Sigma1 reaches Sigma3
    assert "Sigma3" not in TABLE_D1["Sigma1"]
    # only the integrator modes reach Sigma4_check, only from Sigma1_check
    assert [m for m, row in TABLE_D1.items() if "Sigma4_check" in row] == [
        "Sigma1_check",
        "Sigma4_check",
    ]


@pytest.mark.parametrize("which", ["smooth", "hard"])
def test_every_set_point_tracked_and_limits_kept(runs, which):
    run = runs[which]
    tr = run.trace
    assert tr.failure == ""
    pos = tr.x[:, 1]
    for t0, t1, a, b in EXP3_SCHEDULE.segments:
        k = int(np.searchsorted(tr.t, t1 - 0.05))
        if a == b:
            assert abs(pos[k] - b) <= TRACK_TOL, (t1, pos[k], b)
        else:  # the ramp (Fig. 7.4, 12-18 s)
            sel = (tr.t >= t0 + 2.0) & (tr.t <= t1)
            err = np.max(np.abs(pos[sel] - run.x_d[sel]))
            assert err <= RAMP_TOL, err
    assert np.max(np.abs(tr.u)) <= 12.0 + 1e-9
    assert np.max(tr.peaks["x"][:4][[0]]) <= 0.44  # the UoD of phi
    assert tr.peaks["udot"][0] <= 1000.0 * (1 + 1e-6)


@pytest.mark.parametrize("which", ["smooth", "hard"])
def test_valid_da_never_left_and_thm_4_3_1_at_every_switch(runs, which):
    run = runs[which]
    assert np.max(run.da_ratio) <= 1.0 + 1e-6
    assert lyapunov_check(run) == []
    # the Lyapunov function changed, and the integrator subsystem was used
    assert len(run.lyapunov_switches) >= 2
    assert set(run.trace.mode.tolist()) == set(range(len(MODES)))  # all five
    assert set(run.lyapunov.tolist()) == {0, 1, 2}  # V1, V2 and V3
    # the integrator-enhanced controller tracks the ramp
    sel = (run.trace.t > 13.0) & (run.trace.t < 17.5)
    assert np.all(run.trace.mode[sel] == 4)


def test_smoothing_makes_the_switch_jump_smaller(runs, design):
    on, _ = switch_jumps(runs["smooth"], design)
    off, _ = switch_jumps(runs["hard"], design)
    print(f"largest switch jump of v: smoothing {on:.4g} V, hard {off:.4g} V")
    assert off > 0.1
    assert on < 0.2 * off


def test_run_refuses_a_rule_base_of_other_modes(design):
    from tsstudio.model.rfs import Partition, RuleBase

    p = Partition.trapezoids("u", ("S", "L"), (0.1, 0.2))
    other = RuleBase.from_table(("a", "b"), (p,), {"a": ("a", "b"), "b": ("a", "b")})
    with pytest.raises(SpecError, match="rules: Exp. III needs the modes"):
        run_exp3(design, EXP3.scenario, rules=other)


def test_sigma1_to_sigma3_has_no_common_p(design):
    """Why Sigma1 -> Sigma3 passes through Sigma2: no P for both, with a proof."""
    from tsstudio.errors import InfeasibleError
    from tsstudio.plants.registry import get_plant
    from tsstudio.synthesis.switched import _model, common_lyapunov

    base = EXP3.spec.base
    model = _model(base, get_plant("pendulum"))
    gains = [np.delete(design.gains[j], 4, axis=2) for j in (0, 2)]
    with pytest.raises(InfeasibleError, match="certificate checked") as err:
        common_lyapunov(base, [model, model], gains, 0.0)
    assert err.value.certificate is not None and err.value.certificate.ok


def test_common_q_on_both_solver_paths(design):
    """lmi.common's merged problem: the cvxpy and the direct Clarabel path agree."""
    from tsstudio.lmi.backends import ClarabelBackend, CvxpyBackend
    from tsstudio.plants.registry import get_plant
    from tsstudio.synthesis.switched import _model, common_lyapunov

    base = EXP3.spec.base
    model = _model(base, get_plant("pendulum"))
    gains = [np.delete(design.gains[j], 4, axis=2) for j in (0, 1)]
    dets = [
        np.linalg.det(common_lyapunov(base, [model, model], gains, 0.1, be)[0])
        for be in (ClarabelBackend(), CvxpyBackend())
    ]
    assert dets[1] == pytest.approx(dets[0], rel=1e-4)
    assert dets[0] == pytest.approx(design.lyapunov[0].det_Q, rel=1e-6)
