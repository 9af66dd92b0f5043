"""Independent verification: it passes real designs and rejects false ones."""

import dataclasses

import numpy as np
import pytest

from tsstudio.presets import get_preset
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import build_loop, solve_da
from tsstudio.synthesis.verify import check_lmis, verify


def test_pendulum_exp1_is_verified():
    # issue 2: certificate_ok, vdot_ok, 0 violations in >= 1000 Monte-Carlo runs
    d = synthesize(get_preset("pendulum/exp-1").spec)
    v = d.verification
    assert v.verdict == "certified" and v.certified_level == 1.0
    assert v.certificate_ok and v.min_margin > 0 and v.bounds_proven
    assert v.vdot_ok and v.vdot_samples >= 100_000 and v.vdot_max_ratio < 0
    assert v.mc_runs >= 1000 and v.mc_violations == 0
    assert v.lmi_checked == 48 + 16 + 16 + 2


def test_uod_crossing_design_is_rejected():
    # P2 of Ex. 2.2.3 crosses the UoD: the LMIs hold for the T-S model but the
    # nonlinear plant has V' > 0 in the DA, and trajectories leave it.
    d = synthesize(
        get_preset("textbook/ex-2.2.3-p2").spec.replace(mc_runs=200, samples=20_000)
    )
    v = d.verification
    assert v.lmi_ok  # the LMIs themselves hold, for the T-S model
    # but the DA leaves the UoD where the model is exact: no proof (issue 9) ...
    assert not v.certificate_ok and v.certified_level < 0.5 * d.eta
    # ... and a counterexample on the nonlinear plant
    assert not v.vdot_ok and v.mc_violations > 0
    assert v.verdict == "refuted" and not v.ok
    x = np.array(v.counterexample)
    assert x @ d.P @ x <= d.eta * (1 + 1e-9)


def test_inflated_level_is_caught():
    spec = get_preset("pendulum/exp-1").spec
    syn = solve_da(spec)
    d = synthesize(spec, verify=False)
    loop = build_loop(syn, spec)
    bad = dataclasses.replace(d, eta=9.0)  # claim a 9x larger level
    v = verify(bad, syn, loop, samples=20_000, mc_runs=300)
    assert not v.ok
    assert not v.vdot_ok or v.mc_violations > 0


def test_check_lmis_sees_a_wrong_gain():
    spec = get_preset("textbook/ex-3.2.2").spec
    syn = solve_da(spec)
    d = synthesize(spec, verify=False)
    margin, _, _ = check_lmis(d, syn)
    assert margin > 0
    H = d.H.copy()
    H[1] *= 1.5  # auxiliary gain outside L(H): box (3.21b) fails
    margin2, label, _ = check_lmis(dataclasses.replace(d, H=H), syn)
    assert margin2 < 0 and "amplitude box" in label
    bigger = dataclasses.replace(d, P=d.P / 1.1)  # a 10 % larger claimed DA
    margin3, _, _ = check_lmis(bigger, syn)
    assert margin3 < 0


def test_vertex_plant_design_is_verified():
    rng = np.random.default_rng(7)
    A0 = np.array([[0.0, 1.0], [1.0, -0.5]])
    A = np.stack([A0, A0 + 0.2 * rng.normal(size=(2, 2))])
    B = np.repeat(np.array([[[0.0], [1.0]]]), 2, axis=0)
    from tsstudio.synthesis.design import DesignSpec

    spec = DesignSpec(
        plant="ts-vertices",
        uod={},
        u_max=np.array([1.0]),
        alpha=0.5,
        vertices_A=A,
        vertices_B=B,
        state_names=("p", "v"),
        x_max={"p": 2.0},
        mc_runs=300,
        samples=20_000,
        enlarge=True,
    )
    d = synthesize(spec)
    v = d.verification
    # the LMIs put the DA's edge on the limit |p| <= 2 (3.5a): no room to grow,
    # and the level they certify is the design's
    assert d.level.stop.startswith("state limit") and d.eta == 1.0
    assert np.sqrt(d.Q[0, 0]) == pytest.approx(2.0, rel=1e-5)
    assert v.verdict == "certified", v.summary()
    # without the limit Alg. 3.2.1 part 2 enlarges it: backed by samples only
    # (here the solver's point even misses an amplitude box by ~1.6e-6, so not
    # even the LMI level is proven)
    d = synthesize(spec.replace(x_max={}))
    v = d.verification
    assert d.eta > 1.2 and d.level.stop.startswith("V' >= 0"), d.level.stop
    assert v.verdict == "sample-backed", v.summary()
    assert v.certified_level < d.eta and v.counterexample is None


def test_monte_carlo_on_two_cores_counts_the_same(monkeypatch):
    # forked workers (single-threaded callers only) must not change the verdict
    import tsstudio.sim.parallel as parallel_mod
    from tsstudio.synthesis.verify import monte_carlo

    monkeypatch.setattr(parallel_mod.threading, "active_count", lambda: 1)  # force fork

    spec = get_preset("textbook/ex-2.2.3-p2").spec
    syn = solve_da(spec)
    d = synthesize(spec, verify=False)
    loop = build_loop(syn, spec)
    counts = [
        monte_carlo(
            loop,
            d.P,
            d.eta,
            300,
            10.0,
            syn.model.A,
            syn.model.B,
            np.random.default_rng(3),
            workers=k,
        )[0]
        for k in (1, 2)
    ]
    assert counts[0] == counts[1]
    assert counts[0]["violations"] > 0 and counts[0]["runs"] == 300


@pytest.mark.parametrize(
    "preset, proof_says, final",
    [
        ("pendulum/exp-1", "certified", "certified"),
        # no proof (the DA crosses the UoD): the verdict waits for the samples,
        # which refute it
        ("textbook/ex-2.2.3-p2", None, "refuted"),
    ],
)
def test_the_proof_is_told_before_the_sampled_checks(preset, proof_says, final):
    # issue 10: a studio shows a proof's verdict at once; the proof told is the
    # final verification's, and it arrives before any V' sample or run
    events: list[str] = []
    told = []

    def on_proof(design, proof):
        events.append("proof")
        told.append((design, proof))

    spec = get_preset(preset).spec.replace(mc_runs=100, samples=5_000)
    d = synthesize(
        spec,
        progress=lambda phase, frac: events.append(phase),
        on_proof=on_proof,
    )
    v = d.verification
    assert len(told) >= 1
    design, proof = told[-1]
    assert proof.verdict == proof_says and v.verdict == final
    assert design.eta == d.eta and np.array_equal(design.P, d.P)
    assert proof.certified == v.certificate_ok
    assert proof.certified_level == v.certified_level
    assert (proof.min_margin, proof.binding) == (v.min_margin, v.binding)
    assert v.reasons[: len(proof.reasons)] == proof.reasons
    first = events.index("proof")
    sampled = [i for i, e in enumerate(events) if e.startswith("verification: ")]
    assert sampled and min(
        i for i in sampled if "sampled" in events[i] or "Monte" in events[i]
    ) > first


def test_a_given_proof_is_not_told_again_but_a_repaired_levels_is():
    # the studio's checks lane gets the proof made on the proof lane: it is
    # reused (not told twice); each level the repair loop (§5.3) lowers to gets
    # its own proof, told before its sampled checks
    from tsstudio.synthesis import pipeline
    from tsstudio.synthesis.verify import prove

    spec = get_preset("textbook/alg-3.2.1").spec.replace(mc_runs=100, samples=5_000)
    d = pipeline.solved(spec)
    proof = prove(d, d.synthesis)
    told = []
    v = pipeline.verified(
        d, on_proof=lambda design, pr: told.append((design.eta, pr)), proof=proof
    )
    assert v.eta < d.eta  # the samples found a counterexample: lowered
    assert [eta for eta, _ in told] == sorted({eta for eta, _ in told}, reverse=True)
    assert told and all(eta < d.eta for eta, _ in told) and told[-1][0] == v.eta
    last = told[-1][1]
    assert last.certified_level == v.verification.certified_level
    assert v.verification.reasons[: len(last.reasons)] == last.reasons
