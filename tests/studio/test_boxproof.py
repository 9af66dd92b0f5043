"""The box-cover proof (issue 9): it reaches beyond eta0 and it can fail."""

import numpy as np
import pytest

from tsstudio.ellipsoid import boundary_samples
from tsstudio.presets import get_preset
from tsstudio.synthesis import boxproof as bp
from tsstudio.synthesis.level import optimize_uod, vdot
from tsstudio.synthesis.pipeline import synthesize

BUDGET = bp.BoxBudget(max_boxes=400, max_depth=10, seconds=60.0)


@pytest.fixture(scope="module")
def textbook():
    spec = get_preset("textbook/alg-3.2.1").spec
    design = synthesize(spec, verify=False)
    syn, _ = optimize_uod(spec, None)
    return design, syn


def test_proof_reaches_beyond_the_lmi_level_and_the_uod(textbook):
    # Table 3.1: the LMIs fail on all pairs (approximate PDC premise) and the
    # model is exact only on |x1| <= 1.257; the cover proves eta = 1.1 > eta0
    d, syn = textbook
    chk = bp.check_level(d, syn, 1.1, BUDGET)
    assert chk.ok and chk.boxes > 1
    ext = np.sqrt(1.1 * np.linalg.inv(d.P)[0, 0])
    assert ext > syn.uod["x1"][1]  # the proven DA leaves the UoD


def test_proof_fails_where_samples_find_a_counterexample(textbook):
    d, syn = textbook
    eta = 3.0
    x = boundary_samples(d.P, eta, 20_000, np.random.default_rng(0))
    assert np.any(vdot(d.loop, d.P, x, None) >= 0)  # a real counterexample
    chk = bp.check_level(d, syn, eta, BUDGET)
    assert not chk.ok


def test_prove_level_search_stays_below_a_refuted_level(textbook):
    d, syn = textbook
    proof = bp.prove_level(d, syn, bp.BoxBudget(seconds=30.0, levels=4), lo=0.0, hi=3.0)
    assert 1.0 <= proof.level < 3.0
    assert proof.boxes > 0 and "box proof" in proof.line()


def test_not_applicable_gives_no_proof():
    spec = get_preset("textbook/gina-2in").spec
    d = synthesize(spec.replace(mc_runs=0, samples=1000), verify=False)
    from tsstudio.synthesis.solve import solve_da

    proof = bp.prove_level(d, solve_da(spec), hi=2.0)
    assert proof.level == 0.0 and "not applicable" in proof.reason
