"""The graded verdict (issue 9): certified is a proof, refuted has a counterexample.

Each test is a path where a design was once called something it is not.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.presets import get_preset
from tsstudio.sim.parallel import run_forked
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.level import enlarge
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import build_loop, build_model, solve_da
from tsstudio.synthesis.verify import (
    MIN_BACKING_RUNS,
    check_lmis,
    monte_carlo,
    needed_pairs,
    verify,
)


def _pendulum_without_actuator(**kw: object) -> DesignSpec:
    return get_preset("pendulum/exp-1").spec.replace(
        udot_max=None, tau=None, u_max=np.array([16.0]), alpha=1.0, **kw
    )


def test_diagonal_pairs_are_refused_where_b_differs(monkeypatch):
    # issue 9: without the actuator the pendulum's b(theta) differs between
    # vertices, so the i = j form of Thm 3.2.3 is not exact: refused, by name
    spec = _pendulum_without_actuator(pairs="diagonal", mc_runs=100, samples=5000)
    assert not build_model(spec).common_B
    with pytest.raises(SpecError, match=r"design.pairs = 'diagonal'.*common input"):
        synthesize(spec)
    # and should a diagonal design get through anyway, the verification checks
    # every pair (i, j): the case of the issue (all-pairs margin about -5.4)
    import tsstudio.synthesis.solve as solve_mod

    monkeypatch.setattr(
        solve_mod, "lyapunov_pairs", lambda s, m: tuple((i, i) for i in range(m.r))
    )
    v = synthesize(spec).verification
    assert not v.lmi_ok and v.min_margin < -1 and "input matrices differ" in v.binding
    assert v.lmi_checked > 16 * 16
    # the LMIs prove nothing then; only the box cover, which checks every plant
    # vertex against every controller corner on each box, may prove the level
    proof = [r for r in v.reasons if r.startswith("box proof:")]
    assert proof and (v.verdict != "certified" or "proven" in proof[0])
    assert v.counterexample is None  # and the plant agrees: no counterexample
    monkeypatch.undo()
    # "auto" takes every pair: a smaller DA, and a real certificate
    d = synthesize(_pendulum_without_actuator(mc_runs=100, samples=5000))
    assert d.families["Lyapunov (2.48a), Lemma 2.2.2"] == 16 * 16 * 2
    assert d.verification.verdict == "certified"


def test_needed_pairs_widen_where_the_diagonal_is_not_exact():
    spec = get_preset("textbook/alg-3.2.1").spec.replace(
        uod={"x1": 1.27}, uod_search={}
    )
    syn = solve_da(spec)
    pairs, tag = needed_pairs(syn)
    assert all(i == j for i, j in syn.data.pairs)
    assert len(pairs) == syn.model.r**2 and "approximate PDC" in tag
    exact = solve_da(get_preset("textbook/ex-3.2.2").spec)
    assert needed_pairs(exact) == (exact.data.pairs, "")


def test_nan_margins_fail():
    spec = get_preset("textbook/ex-3.2.2").spec
    syn = solve_da(spec)
    d = synthesize(spec, verify=False)
    assert check_lmis(d, syn)[0] > 0
    F = d.gains.copy()
    F[0, 0, 0] = np.nan
    margin, label, _ = check_lmis(dataclasses.replace(d, gains=F), syn)
    assert margin == -np.inf and "j=1" in label


def test_enlargement_stops_at_a_nan_vdot():
    spec = get_preset("textbook/ex-3.2.2").spec
    syn = solve_da(spec)
    loop = build_loop(syn, spec)
    nan_loop = dataclasses.replace(
        loop, plant_field=lambda x, u, w: np.full_like(x, np.nan)
    )
    P = np.linalg.inv(syn.sol.Q)
    rng = np.random.default_rng(0)
    eta, stop = enlarge(nan_loop, P, 1.0, syn.model, {}, 2000, 0.01, rng)
    assert eta == 1.0 and stop.startswith("V' >= 0")
    eta_ok, _ = enlarge(loop, P, 1.0, syn.model, {}, 2000, 0.01, rng)
    assert eta_ok > 1.0  # the same call grows on the real loop


def _slow_vertex_spec(**kw: object) -> DesignSpec:
    A = np.array([[[0.0, 1.0], [-0.05, -0.3]], [[0.0, 1.0], [0.05, -0.3]]])
    B = np.repeat(np.array([[[0.0], [1.0]]]), 2, axis=0)
    base = dict(
        plant="ts-vertices",
        uod={},
        u_max=np.array([1.0]),
        alpha=0.05,
        vertices_A=A,
        vertices_B=B,
        state_names=("p", "v"),
        x_max={"p": 2.0},
        mc_runs=200,
        samples=20_000,
        mc_t_end=1.0,
    )
    base.update(kw)
    return DesignSpec(**base)


def test_a_run_that_has_not_arrived_is_no_violation():
    # issue 9: alpha = 0.05 promises V(1 s) <= 0.95 V(0), not arrival by 1 s
    d = synthesize(_slow_vertex_spec())
    v = d.verification
    assert v.verdict == "certified", v.reasons
    assert v.mc_runs == 200 and v.mc_violations == 0
    assert "not_converged" not in v.mc_details


def test_the_monte_carlo_decay_claim_can_fail():
    spec = get_preset("textbook/ex-3.2.2").spec
    syn = solve_da(spec)
    d = synthesize(spec, verify=False)
    loop = build_loop(syn, spec)
    args = (loop, d.P, d.eta, 200, 2.0, syn.model.A, syn.model.B)
    honest, _ = monte_carlo(*args, np.random.default_rng(1), alpha=d.alpha)
    assert honest["violations"] == 0
    bragging, x0 = monte_carlo(*args, np.random.default_rng(1), alpha=20.0)
    assert bragging["decay"] > 0 and bragging["first"] >= 0
    assert x0.shape == (200, 3)


def test_no_proof_means_runs_are_made():
    # issue 9: "ok" with zero Monte-Carlo runs; now a design without a proof
    # gets MIN_BACKING_RUNS runs before it may be called sample-backed
    spec = get_preset("textbook/alg-3.2.1").spec.replace(
        uod={"x1": 1.27}, uod_search={}, mc_runs=0, samples=20_000
    )
    d = synthesize(spec)
    v = d.verification
    assert v.verdict == "sample-backed" and v.mc_runs == MIN_BACKING_RUNS
    assert any("no runs were asked for" in r for r in v.reasons)


def test_a_certified_level_beyond_the_uod_is_not_claimed():
    # uod_in_lmi off: the LMIs hold for the T-S model but the DA crosses the
    # UoD where the model is exact; the certified level stops at the UoD
    spec = get_preset("textbook/ex-2.2.3-p3").spec.replace(mc_runs=100, samples=5000)
    d = synthesize(spec)
    v = d.verification
    assert v.lmi_ok and not v.certificate_ok
    Pinv = np.linalg.inv(d.P)
    exact = 1.6**2 / Pinv[0, 0]  # the level whose DA touches |x1| = 1.6
    assert v.certified_level >= exact * (1 - 1e-9)  # (a box proof may add to it)
    assert v.certified_level < d.eta and v.verdict != "certified"
    uod = "model: the DA keeps the UoD |x1| <= 1.6"
    assert any(r.startswith(uod) for r in v.reasons)


def test_verify_sees_a_claimed_level_the_plant_refutes():
    spec = get_preset("pendulum/exp-1").spec
    syn = solve_da(spec)
    d = synthesize(spec, verify=False)
    v = verify(
        dataclasses.replace(d, eta=9.0),
        syn,
        build_loop(syn, spec),
        samples=20_000,
        mc_runs=100,
    )
    assert v.verdict == "refuted" and v.counterexample is not None
    x = np.array(v.counterexample)
    assert x @ d.P @ x <= 9.0 * (1 + 1e-9)


def test_a_forked_workers_error_text_reaches_the_parent():
    def boom(part: np.ndarray) -> np.ndarray:
        if part[0] >= 5:
            raise ValueError(f"part starting at {part[0]} is cursed")
        return part

    parts = [np.arange(0, 5), np.arange(5, 10)]
    with pytest.raises(RuntimeError, match="ValueError: part starting at 5 is cursed"):
        run_forked(boom, parts)
    assert [p.tolist() for p in run_forked(lambda p: p * 2, parts)] == [
        [0, 2, 4, 6, 8],
        [10, 12, 14, 16, 18],
    ]


def test_a_failed_lsoda_run_says_so():
    # issue 9: a failed LSODA run returned a truncated trace without a word
    from tsstudio.sim.integrate import simulate

    spec = get_preset("textbook/ex-3.2.2").spec
    syn = solve_da(spec)
    loop = build_loop(syn, spec)
    fine = simulate(loop, np.array([0.1, 0.0, 0.0]), 1.0, ("x1", "x2", "u"))
    assert fine.failure == "" and fine.t[-1] == pytest.approx(1.0)
    blowup = dataclasses.replace(loop, plant_field=lambda x, u, w: x**3)
    tr = simulate(blowup, np.array([5.0, 5.0, 0.0]), 10.0, ("x1", "x2", "u"))
    assert tr.t[-1] < 10.0 and tr.failure.startswith("LSODA stopped at t = ")
    assert tr.events[-1][1] == tr.failure


def test_a_loop_too_fast_for_the_monte_carlo_budgets(monkeypatch):
    """A loop whose runs need more steps than the budgets (huge gains: steps of
    1e-7 s, the VTOL's linear error gain at alpha 1.3) is not integrated for
    hours: fewer runs are made and said; none when one run exceeds
    ``MC_RUN_STEPS``, and then only a proof can carry the verdict."""
    from tsstudio.synthesis import verify as vmod

    spec = get_preset("textbook/ex-3.2.2").spec.replace(mc_runs=200)
    syn = solve_da(spec)
    dt = vmod.mc_step(build_loop(syn, spec), syn.model.A, syn.model.B)
    steps = int(np.ceil(spec.mc_t_end / dt))
    monkeypatch.setattr(vmod, "MC_ROW_STEPS", 37 * steps)
    v = synthesize(spec).verification
    assert v.verdict == "certified" and v.mc_runs == 37, v.reasons
    assert any("37 of the 200 runs asked for made" in r for r in v.reasons)
    monkeypatch.setattr(vmod, "MC_RUN_STEPS", steps - 1)
    v = synthesize(spec).verification
    assert v.verdict == "certified" and v.mc_runs == 0
    assert any("not run" in r and "rests on the proof" in r for r in v.reasons)
    # no proof: the samples cannot back it, and the message names the field
    unproven = get_preset("textbook/alg-3.2.1").spec.replace(
        uod={"x1": 1.27}, uod_search={}, samples=20_000
    )
    monkeypatch.setattr(vmod, "MC_RUN_STEPS", 10)
    with pytest.raises(SpecError, match=r"design\.mc_t_end = .* no proof"):
        synthesize(unproven)
