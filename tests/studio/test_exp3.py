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
    switch_jump_table,
    switch_jumps,
)
from tsstudio.synthesis.solve import build_model
from tsstudio.synthesis.switched import (
    LyapunovSpec,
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
    # the merged blocks ARE the members' own blocks: at random values (one Q,
    # each member's own H, J) the smallest eigenvalues agree block by block
    own = [da_problem(s.data, syn[0].W) for s in syn]
    rng = np.random.default_rng(1)

    def draw(v):
        M = rng.standard_normal((v.rows, v.cols))
        return 0.5 * (M + M.T) if v.symmetric else M

    Q = draw(prob.var("Q"))
    vals, merged = [], {"Q": Q}
    for k, p in enumerate(own):
        mine = {"Q": Q}
        for v in p.variables:
            if v.name != "Q":
                mine[v.name] = merged[f"c{k}.{v.name}"] = draw(v)
        vals.append(p.min_eigenvalues(mine))
    np.testing.assert_allclose(
        prob.min_eigenvalues(merged), np.concatenate(vals), rtol=1e-12, atol=1e-12
    )
    # each block of controller k reads Q and controller k's own variables only
    for b in prob.blocks:
        k = int(b.label.split(":")[0].split()[-1]) - 1
        assert all(t.var == "Q" or t.var.startswith(f"c{k}.") for t in b.terms)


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
    # GINA on the small common DAs keeps u far below u_max = 12 V (§8.4 item 8;
    # not a consequence of the saturation): measured 2.22 V
    assert np.max(np.abs(tr.u)) <= 2.5
    assert np.max(tr.peaks["x"][:4][[0]]) <= 0.44  # the UoD of phi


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


@pytest.mark.parametrize("which", ["smooth", "hard"])
def test_active_lyapunov_function_decays_while_its_set_point_is_constant(
    runs, design, which
):
    """Independent of the law: V_k(x - x_t*) from the design's own P_k (5 x 5 for
    V1, V2; 6 x 6 for V3) along the trace, over every pair of samples with the
    same active V_k and the same x_t*: V(t + h) <= V(t) exp(-alpha_k h)."""
    run = runs[which]
    tr = run.trace
    e = tr.x - tr.x_t
    V = np.full(len(tr.t), np.nan)
    for k, lv in enumerate(design.lyapunov):
        sel = run.lyapunov == k
        idx = list(range(6)) if lv.integrator else [0, 1, 2, 3, 5]
        ek = e[sel][:, idx]
        V[sel] = np.einsum("ni,ij,nj->n", ek, lv.P, ek) / lv.eta
    same = (run.lyapunov[1:] == run.lyapunov[:-1]) & np.all(
        tr.x_t[1:] == tr.x_t[:-1], axis=1
    )
    assert same.mean() > 0.9  # the check covers most of the run (measured 0.97)
    alpha = np.array([design.lyapunov[k].alpha for k in run.lyapunov[:-1]])
    bound = V[:-1] * np.exp(-alpha * np.diff(tr.t))
    excess = (V[1:] - bound)[same] / np.maximum(V[:-1][same], 1e-12)
    assert np.max(excess) <= 1e-9, float(np.max(excess))  # measured -3.4e-5
    assert np.max(V) <= 1.0 + 1e-6  # inside the active DA


def test_smoothing_makes_the_switch_jumps_of_v_and_u_smaller(runs):
    """switching.switch_jumps on v and on u (0.1 s window), at the switches with a
    constant set point: measured v 0.097 vs 1.11 V, u 0.094 vs 0.78 V."""
    (on_v, on_u), (off_v, off_u) = (switch_jumps(runs[w]) for w in ("smooth", "hard"))
    n_on = int(switch_jump_table(runs["smooth"])[2].sum())
    n_off = int(switch_jump_table(runs["hard"])[2].sum())
    print(
        f"largest switch jump: v smoothing {on_v:.4g} V, hard {off_v:.4g} V; "
        f"u smoothing {on_u:.4g} V, hard {off_u:.4g} V ({n_on}, {n_off} switches)"
    )
    assert n_on >= 5 and n_off >= 5
    assert off_v > 0.5 and off_u > 0.5
    assert on_v < 0.15 * off_v
    assert on_u < 0.2 * off_u


def test_switch_jump_table_skips_set_point_moves(runs):
    """At 24 s the new set point and a switch coincide: not counted (the jump
    there is the set-point step, larger than any counted one)."""
    jv, _, counted = switch_jump_table(runs["smooth"])
    ts = np.array([s[0] for s in runs["smooth"].trace.switches])
    at24 = np.flatnonzero(np.isclose(ts, 24.0))
    assert at24.size == 1 and not counted[at24[0]]
    assert jv[at24[0]] > 5 * np.max(jv[counted])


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
    from tsstudio.synthesis.switched import common_lyapunov

    base = EXP3.spec.base
    model = build_model(base, plant=get_plant("pendulum"))
    gains = [np.delete(design.gains[j], 4, axis=2) for j in (0, 2)]
    with pytest.raises(InfeasibleError, match="certificate checked") as err:
        common_lyapunov(base, [model, model], gains, 0.0)
    assert err.value.certificate is not None and err.value.certificate.ok


def test_common_q_on_both_solver_paths(design):
    """lmi.common's merged problem: the cvxpy and the direct Clarabel path agree."""
    from tsstudio.lmi.backends import ClarabelBackend, CvxpyBackend
    from tsstudio.plants.registry import get_plant
    from tsstudio.synthesis.switched import common_lyapunov

    base = EXP3.spec.base
    model = build_model(base, plant=get_plant("pendulum"))
    gains = [np.delete(design.gains[j], 4, axis=2) for j in (0, 1)]
    dets = [
        np.linalg.det(common_lyapunov(base, [model, model], gains, 0.1, be)[0])
        for be in (ClarabelBackend(), CvxpyBackend())
    ]
    assert dets[1] == pytest.approx(dets[0], rel=1e-4)
    assert dets[0] == pytest.approx(design.lyapunov[0].det_Q, rel=1e-6)


def test_malformed_switched_specs_are_refused():
    sp = EXP3.spec
    with pytest.raises(SpecError, match=r"lyapunov\.V0\.controllers: give at least"):
        LyapunovSpec("V0", (), 0.1)
    for bad in (float("inf"), float("nan"), -0.1, "x"):
        with pytest.raises(SpecError, match=r"lyapunov\.V0\.alpha"):
            LyapunovSpec("V0", (0,), bad)
    with pytest.raises(SpecError, match="repeats"):
        LyapunovSpec("V0", (0, 0), 0.1)
    with pytest.raises(SpecError, match="leak"):
        dataclasses.replace(sp, leak=float("inf"))
    with pytest.raises(SpecError, match="joint_alpha"):
        dataclasses.replace(sp, joint_alpha=float("nan"))
    with pytest.raises(SpecError, match="at least one Lyapunov"):
        dataclasses.replace(sp, lyapunov=())
    # the default leak is the preset's (V3 is infeasible at leak 1 and 2)
    assert SwitchedSpec(sp.base, sp.controllers, sp.lyapunov).leak == sp.leak == 15.0


def test_common_lyapunov_runs_solves_cascade(design, monkeypatch):
    """switched calls synthesis.solve.cascade (no copy): its fixed-gain proof and
    its phase-1 steps appear; no private helper of solve is imported."""
    import ast
    import inspect

    import tsstudio.synthesis.solve as solve_mod
    import tsstudio.synthesis.switched as sw
    from tsstudio.errors import InfeasibleError, NumericallyHardError
    from tsstudio.lmi.backends import ClarabelBackend
    from tsstudio.plants.registry import get_plant

    tree = ast.parse(inspect.getsource(sw))
    private = [
        a.name
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom)
        and (node.module or "").startswith("tsstudio")
        for a in node.names
        if a.name.startswith("_")
    ]
    assert private == []
    base = EXP3.spec.base
    model = build_model(base, plant=get_plant("pendulum"))
    gains = [np.delete(design.gains[j], 4, axis=2) for j in (0, 1)]
    # alpha no fixed gain reaches: the proof names the member controller
    with pytest.raises(
        InfeasibleError, match=r"controller 1: Lyapunov LMIs: infeasible"
    ):
        sw.common_lyapunov(base, [model, model], gains, 1000.0)
    # every path cut to 3 iterations: the whole cascade runs, no proof
    monkeypatch.setattr(solve_mod, "_other_path", lambda b: ClarabelBackend(max_iter=3))
    with pytest.raises(NumericallyHardError, match="not shown infeasible") as err:
        sw.common_lyapunov(
            base, [model, model], gains, 0.1, ClarabelBackend(max_iter=3)
        )
    tried = " | ".join(err.value.tried)
    assert "phase 1 of the Lyapunov family with Q >= I" in tried
    assert "phase 1 (max t, blocks >= t I)" in tried


def test_common_problem_refuses_bad_members_with_spec_error(design):
    syn = [d.synthesis for d in design.lyapunov[0].designs]
    other = design.lyapunov[2].designs[0].synthesis  # 6 states, V1 has 5
    with pytest.raises(SpecError, match="at least one controller"):
        common_problem([], syn[0].W)
    with pytest.raises(SpecError, match="controller 2 has 6 states"):
        common_problem([syn[0].data, other.data], syn[0].W)
