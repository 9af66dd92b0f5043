"""'Infeasible' only with a proof (issue 10, docs/decisions.md §4.y).

The numpy check of Farkas rays (tsstudio.lmi.certificate), a DA problem that
stalls the direct Clarabel path but that the cascade solves to a verified
design, a weakly infeasible DA problem proven infeasible by a checked ray, and
the "numerically hard, not shown infeasible" answer when every path stalls.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import random_vertex_spec
from tsstudio.errors import InfeasibleError, NumericallyHardError
from tsstudio.lmi import ClarabelBackend
from tsstudio.lmi.certificate import check_infeasibility, clip_ray, svec_to_matrix
from tsstudio.lmi.setpoint import da_problem
from tsstudio.synthesis import solve as solve_mod
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import homogeneous_problem, solve_da

SQ2 = np.sqrt(2.0)

# Random common-B systems without an actuator model, as bench/bench_lmi.py's
# random_spec draws them but with the vertices spread 0.5 around the centre
# (spectral abscissa 0.5). Found by searching seeds 0-39 of (n, m, r) =
# (5, 2, 4) on the landed code (before this change, solve_da raised
# "infeasible or numerically hard" for all of these):
STALLS_DIRECT = 7  # direct path NumericalError, cvxpy optimal_inaccurate
WEAKLY_INFEASIBLE = 11  # every path NumericalError; Q -> 0 only


def random_common_b(seed: int, n: int = 5, m: int = 2, r: int = 4) -> DesignSpec:
    """A random open-loop-unstable T-S system with a common B, |x_i| <= 1."""
    return random_vertex_spec(
        r, n, m, seed, 0.5, actuator=False, mc_runs=200, samples=20_000
    )


def _first_problem(spec: DesignSpec):
    """The DA problem solve_da hands the backend first (diagonal scaling)."""
    captured = {}
    real = solve_mod._cascade

    def spy(data, W0, backend):
        captured["problem"] = da_problem(data, W0)
        return real(data, W0, backend)

    solve_mod._cascade = spy
    try:
        solve_da(spec)
    except InfeasibleError:
        pass
    finally:
        solve_mod._cascade = real
    return captured["problem"]


# --- the checker on hand-made data -------------------------------------------


def _tiny():
    """[[x, 1], [1, -x]] >= 0 has no solution (det = -x^2 - 1).

    Clarabel's svec of the block (lower triangle by rows, off-diagonal times
    sqrt 2) is s = (x, sqrt2, -x) = b - A x with b = (0, sqrt2, 0) and
    A = (-1, 0, 1)^T. Z = [[1, -1], [-1, 1]] >= 0 is a Farkas ray: A^T z =
    -1 + 1 = 0 and b^T z = sqrt2 * (-sqrt2) = -2.
    """
    A = np.array([[-1.0], [0.0], [1.0]])
    b = np.array([0.0, SQ2, 0.0])
    z = np.array([1.0, -SQ2, 1.0])
    return A, b, [("psd", 2)], z


def test_checker_confirms_a_hand_made_ray():
    A, b, cones, z = _tiny()
    assert svec_to_matrix(z, 2) == pytest.approx(np.array([[1.0, -1.0], [-1.0, 1.0]]))
    chk = check_infeasibility(A, b, cones, z)
    assert chk.ok, chk.reason
    assert chk.bz == pytest.approx(-2.0)
    assert chk.residual == pytest.approx(0.0, abs=1e-15)
    assert "b^T z = -2" in chk.summary()


def test_checker_rejects_garbage_rays():
    A, b, cones, z = _tiny()
    # the wrong sign: b^T z > 0 separates nothing
    assert "not negative" in check_infeasibility(A, b, cones, -z).reason
    # A^T z != 0: [[1, -1], [-1, 2]] is PSD, b^T z = -2, but A^T z = 1
    bad = np.array([1.0, -SQ2, 2.0])
    assert "does not separate" in check_infeasibility(A, b, cones, bad).reason
    # outside the dual cone: [[-1, -1], [-1, -1]] + A^T z = 0, b^T z = -2 < 0
    neg = np.array([-1.0, -SQ2, -1.0])
    chk = check_infeasibility(A, b, cones, neg)
    assert not chk.ok and "dual cone" in chk.reason
    assert chk.cone_violation > 0.5  # min eig -2 against max |z_i| = 1.41
    # non-finite entries
    assert not check_infeasibility(A, b, cones, np.array([np.nan, 0.0, 0.0])).ok


@pytest.mark.parametrize(
    ("uvw", "inside"),
    [
        ((-1.0, 0.0, np.exp(-1.0) * 1.001), True),  # -u e^{v/u} = 1 <= e w
        ((-1.0, 0.0, 0.3), False),  # 1 > 0.815
        ((0.0, 1.0, 1.0), True),  # the face u = 0
        ((0.0, -1.0, 1.0), False),
        ((0.1, 0.0, 1.0), False),  # u > 0
        ((-1.0, 5.0, 0.0), False),  # w = 0 with u < 0
        ((-1.0, -3.0, np.exp(2.1)), True),  # e^3 <= e^3.1
        ((-1.0, -3.0, np.exp(1.9)), False),
    ],
)
def test_checker_exponential_dual_cone(uvw, inside):
    # K_exp* = {u < 0, -u exp(v / u) <= e w} u {u = 0, v >= 0, w >= 0}; with
    # A = 0 and b = -z / |z|^2 only the cone test decides
    z = np.array(uvw)
    b = -z / (z @ z)
    chk = check_infeasibility(np.zeros((3, 1)), b, [("exp", 3)], z)
    assert chk.ok is inside, chk


def test_clip_puts_psd_slices_in_the_cone():
    z = np.array([-1.0, -SQ2, -1.0, 2.0])
    out = clip_ray(z, [("psd", 2), ("nonneg", 1)])
    assert np.linalg.eigvalsh(svec_to_matrix(out[:3], 2))[0] >= -1e-15
    assert out[3] == 2.0


# --- DA problems ----------------------------------------------------------------


def test_direct_path_alone_stalls_on_the_reproducer():
    # what a user met before: the direct path gives no answer to take
    problem = _first_problem(random_common_b(STALLS_DIRECT))
    sol = ClarabelBackend().solve(problem)
    assert sol.status == "numerically_hard"
    assert sol.native_status in ("NumericalError", "InsufficientProgress")


def test_cascade_returns_a_design_that_verifies():
    spec = random_common_b(STALLS_DIRECT)
    design = synthesize(spec)
    assert design.solver.name == "cvxpy-clarabel"
    assert design.solver.status in ("optimal", "optimal_inaccurate")
    (note,) = [n for n in design.notes if n.startswith("LMI solve")]
    assert "clarabel-direct: NumericalError" in note and "cvxpy-clarabel" in note
    ver = design.verification
    assert ver is not None and ver.meets("sample-backed"), ver.reasons
    assert ver.lmi_ok and ver.min_margin > 0
    assert ver.mc_violations == 0 and ver.vdot_ok
    # the verification's own LMI check (independent of the solver) passed on
    # every needed LMI of the full problem, with margin
    assert ver.lmi_checked >= sum(design.families.values())
    assert design.det_Q > 0


def test_weakly_infeasible_problem_is_proven_infeasible():
    spec = random_common_b(WEAKLY_INFEASIBLE)
    with pytest.raises(InfeasibleError) as info:
        solve_da(spec)
    err = info.value
    assert not isinstance(err, NumericallyHardError)
    msg = str(err)
    assert "infeasible (certificate checked: " in msg and "\n" not in msg
    assert "tried: clarabel-direct: NumericalError" in msg
    # the ray in the error is re-checked here on the conic data it came with
    conic, ray = err.conic, err.ray
    chk = check_infeasibility(conic.A, conic.b, list(conic.cones), ray)
    assert chk.ok and chk.bz < 0 and chk.residual <= 1e-6 and chk.radius >= 1e6
    # that data is the direct path's own assembly of the homogeneous family
    hom = homogeneous_problem(_first_problem(spec))
    A2, b2 = ClarabelBackend().assemble(hom)[0].A, ClarabelBackend().assemble(hom)[0].b
    assert (abs(A2 - conic.A)).max() == 0 and np.array_equal(b2, conic.b)
    # perturbed or garbage rays are rejected
    rng = np.random.default_rng(0)
    cones = list(conic.cones)
    assert not check_infeasibility(conic.A, conic.b, cones, -ray).ok
    noisy = ray + 1e-2 * np.max(np.abs(ray)) * rng.normal(size=ray.size)
    assert not check_infeasibility(conic.A, conic.b, cones, noisy).ok
    assert not check_infeasibility(
        conic.A, conic.b, cones, rng.normal(size=ray.size)
    ).ok
    dented = ray.copy()
    dented[0] -= 10 * np.max(np.abs(ray))  # first block's (0, 0) entry: min eig < 0
    dent = check_infeasibility(conic.A, conic.b, cones, dented)
    assert not dent.ok and dent.cone_violation > 0.5
    assert dent.worst_cone == "cone 0 (psd 5)"


def test_every_path_stalling_says_numerically_hard(monkeypatch):
    # a feasible problem (textbook Ex. 3.2.2) with every path cut to 3
    # iterations: no proof, so not "infeasible"
    from tsstudio.presets import get_preset

    monkeypatch.setattr(solve_mod, "_other_path", lambda b: ClarabelBackend(max_iter=3))
    spec = get_preset("textbook/ex-3.2.2").spec
    with pytest.raises(NumericallyHardError) as info:
        solve_da(spec, backend=ClarabelBackend(max_iter=3))
    msg = str(info.value)
    assert "numerically hard, not shown infeasible" in msg and "\n" not in msg
    assert msg.count("MaxIterations") >= 3
    assert info.value.label == "numerically hard"
    assert len(info.value.tried) >= 4
    assert all(t.endswith(" s)") for t in info.value.tried)
    assert solve_da(spec).solver.status == "optimal"  # and it is feasible
