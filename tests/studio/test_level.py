"""Algorithm 3.2.1 on Ex. 3.2.2 / Table 3.1 (oracles O4a, O4b)."""

import numpy as np
import pytest

from tsstudio.lmi import CvxpyBackend
from tsstudio.presets import get_preset
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import solve_da


def test_part1_uod_optimisation():
    # O4a: det Q at x1max = 1.27 is 836.50 (+-0.5 %); the optimum lies in [1.2, 1.32]
    spec = get_preset("textbook/alg-3.2.1").spec
    at_127 = solve_da(spec, uod={"x1": 1.27}).det_Q
    assert at_127 == pytest.approx(836.50, rel=5e-3)
    from tsstudio.synthesis.level import optimize_uod

    syn, trace = optimize_uod(spec, CvxpyBackend())
    best = syn.uod["x1"][1]
    assert 1.2 <= best <= 1.32
    assert syn.det_Q >= max(d for _, d in trace) - 1e-6
    assert syn.det_Q / 580.33 == pytest.approx(1.44, abs=0.01)  # "+44 %"
    # unimodal on the sweep: rises then falls
    sweep = sorted(trace[:9])
    k = int(np.argmax([d for _, d in sweep]))
    dets = [d for _, d in sweep]
    assert all(a < b for a, b in zip(dets[:k], dets[1 : k + 1], strict=True))
    assert all(a > b for a, b in zip(dets[k:-1], dets[k + 1 :], strict=True))


def test_part2_level_enlargement_at_thesis_uod():
    # O4b: eta in [1.2, 1.3] (thesis 1.28) with the controller premise on its own
    # 1.6 UoD, 2e5 boundary samples, step 0.01; det(Q~) = det(Q) eta^3 exactly.
    spec = get_preset("textbook/alg-3.2.1").spec.replace(
        uod={"x1": 1.27}, uod_search={}, mc_runs=300
    )
    d = synthesize(spec)
    assert 1.2 <= d.eta <= 1.3
    assert d.level.samples == 200_000 and d.level.stop.startswith("V' >= 0")
    det1 = np.linalg.det(d.level.eta0 * np.linalg.inv(d.P))
    assert d.det_Q == pytest.approx(det1 * d.eta**3, rel=1e-9)
    assert d.det_Q == pytest.approx(1754.30, rel=0.05)
    # the enlarged DA passes the sampled V' check and the Monte-Carlo runs, but
    # the controller blends on its own 1.6 UoD (as the thesis's Table 3.1 needs),
    # so h_j != h_i and only all pairs (i, j) would certify it: they fail, and
    # the studio does not call this DA certified.
    v = d.verification
    assert v.vdot_ok and v.mc_violations == 0
    assert not v.certificate_ok and "approximate PDC" in v.binding
    # the LMIs prove nothing; the box proof (docs/decisions.md §5a) may prove part
    # of the enlarged level within its budget, never the whole of it
    assert v.verdict == "sample-backed" and 0.0 <= v.certified_level < d.eta
    assert v.counterexample is None and not v.lmi_ok
    assert any("PDC premise approximate" in n for n in d.notes)


def test_part2_respects_physical_state_limits():
    # Alg. 3.2.1 line 10: the physical limit (3.5a) stops the enlargement. The
    # limit |x2| <= 2.39 lies beyond the LMI level's DA (|x2| <= 2.28 there, so
    # the LMI box does not bind) and inside the sampled level's (eta ~ 1.2).
    spec = get_preset("textbook/alg-3.2.1").spec.replace(
        uod={"x1": 1.27}, uod_search={}, x_max={"x2": 2.39}, mc_runs=0, samples=20_000
    )
    d = synthesize(spec)
    Qe = d.eta * np.linalg.inv(d.P)
    assert Qe[1, 1] <= 2.39**2 * (1 + 1e-9)
    # the limit stops it, one step early at most, and only after some growth
    assert d.level.stop.startswith("state limit") and d.eta > d.level.eta0 + 0.05
    assert (d.eta + d.level.step) * np.linalg.inv(d.P)[1, 1] > 2.39**2
