"""One co-designed gain for every vertex: ``DesignSpec.gains = "linear"``.

Sec. 12.3 designs the VTOL's error gain (12.21) as "a linear control law" with
the DA (3.24), Rmk 3.2.2: u = F x with one F, where "co-design" gives one F_j
per vertex (PDC). The auxiliary gains H_j, J_j of the saturation polytope stay
one per controller.
"""

from __future__ import annotations

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.lmi import ClarabelBackend, CvxpyBackend
from tsstudio.lmi.setpoint import da_problem
from tsstudio.lmi.symmetry import Symmetry
from tsstudio.presets import get_preset
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import build_model, lyapunov_pairs, solve_da
from tsstudio.tracking.error import project_gain, vtol_error_model
from tsstudio.tracking.lisa_gina import vtol_scenario
from tsstudio.tracking.vtol import evasive_trajectory


def _one_gain(F: np.ndarray) -> bool:
    return bool(np.array_equal(F, np.repeat(F[:1], F.shape[0], axis=0)))


def test_ex_2_2_3_linear_gain_is_the_common_gain_of_the_cross_terms():
    """Ex. 2.2.3 P1 (avoid, (2.46)): the one gain [-3.07, -5.61] with det Q 1.39
    (methods-setpoint.md §1.7, the common gain CLARABEL returns with the cross
    terms), against 2.9224 for the PDC gains; both solvers."""
    spec = get_preset("textbook/ex-2.2.3").spec
    pdc = solve_da(spec, backend=ClarabelBackend())
    for backend in (ClarabelBackend(), CvxpyBackend()):
        lin = solve_da(spec.replace(gains="linear"), backend=backend)
        assert _one_gain(lin.sol.F)
        assert lin.sol.F[0, 0] == pytest.approx([-3.07, -5.61], abs=0.01)
        assert lin.det_Q == pytest.approx(1.3883, rel=1e-3)
    assert pdc.det_Q == pytest.approx(2.9224, rel=5e-3)
    assert not _one_gain(pdc.sol.F)
    # one F box per channel instead of one per controller
    assert lin.solver.lmi_count == pdc.solver.lmi_count - 1


@pytest.mark.parametrize(
    "preset", ["textbook/ex-2.2.3", "textbook/ex-3.2.2", "pendulum/exp-1"]
)
def test_linear_gain_lies_between_pdc_and_its_fixed_gain(preset: str):
    """PDC relaxes the one gain (det Q_linear <= det Q_PDC); the one gain,
    fixed and solved again, keeps at least its DA (its Q, H_j, J_j are
    feasible there); every block holds at the returned point; the pipeline
    certifies it (ex-3.2.2 and exp-1 over-saturate, with an actuator)."""
    spec = get_preset(preset).spec
    be = ClarabelBackend()
    pdc = solve_da(spec.replace(gains="co-design"), backend=be)
    lin = solve_da(spec.replace(gains="linear"), backend=be)
    fixed = solve_da(spec.replace(gains=lin.sol.F[:1]), backend=be)
    assert _one_gain(lin.sol.F)
    assert lin.det_Q <= pdc.det_Q * (1 + 1e-4)
    assert fixed.det_Q >= lin.det_Q * (1 - 1e-4)
    problem = da_problem(lin.data, lin.W)
    sol = be.solve(problem)
    assert sol.ok and problem.min_eigenvalues(sol.values).min() >= -1e-7
    design = synthesize(spec.replace(gains="linear"))
    assert design.verification is not None
    assert design.verification.verdict == "certified"
    assert _one_gain(np.asarray(design.gains))


def test_linear_gain_with_a_symmetry_is_refused():
    spec = get_preset("textbook/ex-2.2.3").spec
    sym = Symmetry(perm=(0, 1), G=np.eye(2))
    with pytest.raises(SpecError, match=r"design\.symmetry.*'linear'"):
        solve_da(spec.replace(gains="linear", symmetry=sym))


def test_vtol_linear_error_gain_keeps_the_decay_on_every_sample():
    """``vtol_scenario(gains="linear")``: one gain for the r = 11 LO samples,
    certified on the LO model; each sample's unsaturated loop then decays
    at least at alpha / 2 (V' <= -alpha V needs Re lambda <= -alpha / 2), which
    the printed (12.21) does not reach (its bound is < 0.134 at alpha 0.66)."""
    alpha = 0.66
    sc = vtol_scenario(alpha=alpha, gains="linear")
    assert sc.F.shape == (2, 8) and sc.gain_times is None
    assert sc.da.verdict == "certified"
    em = vtol_error_model(evasive_trajectory(), 11)
    abscissa = em.abscissae(project_gain(sc.F))
    assert abscissa.shape == (11,)
    assert np.max(abscissa) <= -alpha / 2


def test_a_linear_gain_needs_the_diagonal_pairs_only_where_b_differs():
    """The pendulum without its actuator (b depends on phi: B_i differ): PDC
    needs every pair (i, j), r^2 = 256 (Thm 2.2.2); a linear law's loop
    sum_i h_i (A_i x + B_i sigma(F x)) has no controller blend, so i = j with
    an auxiliary H_i per vertex is exact: 16 pairs, a DA at least as large as
    with all pairs, certified on exactly those pairs (the sampled V' and the
    Monte-Carlo runs of the nonlinear loop agree)."""
    spec = get_preset("pendulum/exp-1").spec.replace(
        udot_max=None, tau=None, u_max=np.array([16.0]), alpha=1.0, gains="linear"
    )
    diag = solve_da(spec)
    every = solve_da(spec.replace(pairs="all"))
    assert diag.data.pairs == tuple((i, i) for i in range(16))
    assert len(every.data.pairs) == 256
    assert diag.det_Q >= every.det_Q * (1 - 1e-4)
    design = synthesize(spec.replace(mc_runs=300, samples=20_000))
    v = design.verification
    assert v is not None and v.verdict == "certified", v.reasons
    assert v.lmi_checked == diag.solver.lmi_count
    assert v.mc_runs == 300 and v.mc_violations == 0 and v.vdot_ok
    # PDC on the same plant needs all 256 pairs
    assert len(solve_da(spec.replace(gains="co-design")).data.pairs) == 256


def test_a_fixed_common_gain_is_a_linear_law_too():
    """Fixed gains that are all the same (one row given) are the same linear
    law: i = j pairs where B_i differ, the DA at least the co-designed one's
    (its Q and H_i are feasible), certified; gains that differ keep all pairs."""
    spec = get_preset("pendulum/exp-1").spec.replace(
        udot_max=None, tau=None, u_max=np.array([16.0]), alpha=1.0, gains="linear"
    )
    lin = solve_da(spec)
    fixed_spec = spec.replace(gains=lin.sol.F[:1], mc_runs=200, samples=20_000)
    fixed = solve_da(fixed_spec)
    assert fixed.data.pairs == tuple((i, i) for i in range(16))
    assert fixed.det_Q >= lin.det_Q * (1 - 1e-4)
    v = synthesize(fixed_spec).verification
    assert v is not None and v.verdict == "certified", v.reasons
    assert v.lmi_checked == fixed.solver.lmi_count
    # "diagonal" is exact for it too: accepted, also by the session's check
    # (lyapunov_pairs on the spec alone), and one row of gains is the same law
    diag = tuple((i, i) for i in range(16))
    one_row = spec.replace(gains=lin.sol.F[0], pairs="diagonal")
    assert lyapunov_pairs(one_row, build_model(one_row)) == diag
    two = np.concatenate([lin.sol.F[:1], 1.01 * lin.sol.F[1:]])
    assert len(solve_da(spec.replace(gains=two)).data.pairs) == 256
