"""Every panel's logic on real viser handles (headless server, no browser)."""

import math

import numpy as np
import pytest

from tests.helpers import wait_for


def test_plant_panel_describes_the_ts_structure(make_ui):
    ui = make_ui()
    text = ui.plant.info.content
    assert "16 vertices" in text and "theta4" in text and "Table C.1" in text
    assert "phi [deg]" in text  # angles shown in degrees
    # issue 9: the proven bounds, with the sampled values beside them
    rows = [r for r in text.splitlines() if r.startswith("| theta")]
    assert len(rows) == 4 and all(r.endswith("| proven |") for r in rows)
    info = ui.session.plant_info()
    for _, _, lo, hi, s_lo, s_hi, proven in info.bounds:
        assert proven and lo <= s_lo <= s_hi <= hi
    ui.plant.preset.value = "textbook/ex-3.2.2"
    assert ui.session.preset == "textbook/ex-3.2.2"
    assert "2 vertices" in ui.plant.info.content


def test_limits_bad_value_changes_nothing(make_ui):
    ui = make_ui()
    before = ui.session.spec
    ui.limits.u_max.value = -3.0
    ui.limits.apply.value = True  # a click
    assert ui.session.spec is before
    assert ui.limits.u_max.value == 16.0  # widget restored
    assert "u_max[0] = -3 V" in ui.limits.status.content
    assert ui.client.notes[-1][0] == "Invalid limits"


def test_limits_apply_converts_degrees(make_ui):
    ui = make_ui()
    assert ui.limits.uod["phi"].value == pytest.approx(math.degrees(0.44), abs=1e-5)
    ui.limits.uod["phi"].value = 20.0
    ui.limits.u_max.value = 12.0
    ui.limits.udot_max.value = 800.0
    ui.limits.apply.value = True
    spec = ui.session.spec
    assert spec.uod["phi"] == pytest.approx(math.radians(20.0))
    assert spec.u_max.tolist() == [12.0] and spec.udot_max.tolist() == [800.0]
    assert ui.limits.status.content == "limits applied"


def test_synthesis_run_verifies_and_draws(make_ui):
    ui = make_ui(mc_runs=200, samples=20_000)
    ui.synthesis.run.value = True
    wait_for(lambda: ui.session.design is not None and not ui.compute.jobs.busy())
    wait_for(lambda: "**certified**" in ui.synthesis.results.content)
    assert "det Q = **3.10" in ui.synthesis.results.content
    wait_for(lambda: ui.da.meshes_drawn >= 2)  # once when solved, once when verified
    assert {"projection", "section", "uod", "paths"} <= set(ui.da.handles)
    assert ui.solved_after is not None and ui.solved_after < 30
    assert ui.synthesis.run.disabled is False and ui.synthesis.cancel.disabled is True


def test_synthesis_settings_are_validated(make_ui):
    ui = make_ui()
    ui.synthesis.lqr_q.value = "1, two, 3"
    ui.synthesis.run.value = True
    assert "LQR Q" in ui.synthesis.phase.content
    assert ui.session.design is None and not ui.compute.jobs.busy()
    ui.synthesis.lqr_q.value = "51467, 71162, 0, 0"
    ui.synthesis.alpha.value = -1.0
    ui.synthesis.run.value = True
    assert "design.alpha = -1" in ui.synthesis.phase.content


def test_infeasible_shows_the_diagnostic(make_ui):
    ui = make_ui()
    ui.synthesis.alpha.value = 50.0
    ui.synthesis.run.value = True
    wait_for(lambda: "infeasible" in ui.synthesis.phase.content)
    assert "Lyapunov" in ui.synthesis.phase.content
    assert ui.client.notes[-1][0] == "Infeasible"
    assert ui.session.design is None


def test_cancel_stops_the_job(make_ui):
    ui = make_ui(mc_runs=100_000)  # long enough to cancel in the Monte-Carlo phase
    ui.synthesis.mc_runs.value = 100_000
    ui.synthesis.run.value = True
    wait_for(lambda: "Monte-Carlo" in ui.synthesis.phase.content, timeout=120)
    ui.synthesis.cancel.value = True
    wait_for(lambda: ui.synthesis.phase.content == "cancelled", timeout=60)
    assert ui.session.design is None
    assert ui.client.notes[-1][0] == "Synthesis cancelled"


def test_simulate_and_play(make_ui):
    ui = make_ui(mc_runs=100, samples=5_000)
    ui.synthesis.run.value = True
    wait_for(lambda: ui.session.design is not None and not ui.compute.jobs.busy())
    ui.sim.start.value = "inside the DA"
    ui.sim.run.value = True
    wait_for(lambda: not ui.compute.jobs.busy())  # the simulation is a job
    tr = ui.session.trace
    assert tr is not None and tr.t[-1] == pytest.approx(5.0)
    assert set(ui.plots) == {"states", "input", "rate", "level"}
    f0 = ui.player.frame
    wait_for(lambda: ui.player.frame > f0 + 5, timeout=10)
    assert ui.sim.clock.content.startswith("frame ")
    ui.sim.play.value = True  # pause
    assert not ui.player.playing
    ui.sim.time.value = 2.0  # scrub
    assert ui.player.t == pytest.approx(2.0, abs=1 / 30)
    # a typed state in display units (deg for phi)
    ui.sim.start.value = "typed"
    ui.sim.typed.value = "5, 0.1, 0, 0, 0"
    ui.sim.run.value = True
    wait_for(lambda: not ui.compute.jobs.busy())
    assert ui.session.trace.x[0, 0] == pytest.approx(np.radians(5.0))
    ui.sim.typed.value = "1, 2"
    ui.sim.run.value = True
    assert "need 5 values" in ui.client.notes[-1][1]


def test_view_axes_and_layers(make_ui):
    ui = make_ui(mc_runs=50, samples=2_000)
    ui.synthesis.run.value = True
    wait_for(lambda: ui.session.design is not None and not ui.compute.jobs.busy())
    drawn = ui.da.meshes_drawn
    ui.view.axes[0].value = "x"
    assert ui.client.notes[-1][0] == "Axes"  # x twice: refused
    ui.view.axes[1].value = "x_dot"
    ui.view.axes[2].value = "u"
    assert ui.da.options.axes == (1, 2, 4)
    assert ui.da.meshes_drawn > drawn
    ui.view.layers["paths"].value = False
    assert "paths" not in ui.da.handles
    ui.view.cameras.value = "Plant"


def test_two_sessions_are_independent(make_ui):
    a, b = make_ui(), make_ui()
    a.limits.u_max.value = 10.0
    a.limits.apply.value = True
    assert a.session.spec.u_max[0] == 10.0
    assert b.session.spec.u_max[0] == 16.0


def test_governor_panel_runs_the_set_point_change(make_ui):
    ui = make_ui(mc_runs=50, samples=2_000)
    g = ui.governor
    assert len(g.targets) == 1 and g.targets[0].value == pytest.approx(0.45)
    g.run.value = True  # no design yet: refused with a message
    assert "run the synthesis first" in g.result.content
    ui.synthesis.run.value = True
    wait_for(lambda: ui.session.design is not None and not ui.compute.jobs.busy())
    g.strategy.value = "optimal (Alg. 6.3.1)"
    g.run.value = True
    wait_for(lambda: not ui.compute.jobs.busy())  # the set-point run is a job
    assert "**reached x_d***" in g.result.content
    tr = ui.session.trace
    assert tr.c[0] < 1.0 and tr.c[-1] == 1.0
    assert tr.x_t[-1][1] == pytest.approx(0.45)
    assert "c" in ui.plots and {"x_r", "x_d"} <= set(ui.da.handles)
    # the DA travels with x_t*
    wait_for(lambda: ui.player.frame > 10, timeout=10)
    k = ui.player.frame
    assert ui.da.handles["projection"].position[1] != 0.0 or tr.x_t[k][1] == 0.0
    g.strategy.value = "none (set point at once)"
    g.run.value = True
    wait_for(lambda: not ui.compute.jobs.busy())
    assert "FAILED" in g.result.content and "UoD left" in g.result.content


def test_synthesis_shows_the_proofs_verdict_before_the_sampled_checks(make_ui):
    # issue 10: the panel shows "certified (proof checked)" with the sampled
    # checks running, then the final verdict (told once), then the paths
    from tsstudio.panels.synthesis import SAMPLED_RUNNING

    ui = make_ui(mc_runs=200, samples=20_000)
    view = ui.job_view("synthesis")
    shown: list[str] = []
    set_result = view.set_result
    view.set_result = lambda text: (shown.append(text), set_result(text))[-1]
    ui.synthesis.run.value = True
    wait_for(lambda: ui.session.design is not None and not ui.compute.jobs.busy())
    wait_for(lambda: any(n[0].startswith("Synthesis") for n in ui.client.notes))
    heads = [t.split("\n", 1)[0] for t in shown]
    proof = next(i for i, h in enumerate(heads) if SAMPLED_RUNNING in h)
    assert heads[proof].startswith("🟢 **certified** (proof checked)")
    assert "200 Monte-Carlo runs" in heads[proof]
    assert "LMIs: all 82 needed hold" in shown[proof]
    assert "\n—\n" not in shown[proof]  # no empty verdict slot of the design's
    assert "V' on the DA's shells" in heads[proof]  # no count the final contradicts
    assert heads[:proof] and heads[proof - 1] == "verifying…"
    final = [i for i, h in enumerate(heads) if h == "🟢 **certified**"]
    assert final and final[0] > proof
    assert "Monte-Carlo: 0 of 200 runs" in shown[final[0]]
    assert "paths: running" in shown[final[0]] and "paths" not in shown[-1]
    assert [n[0] for n in ui.client.notes].count("Synthesis: certified") == 1


def test_a_cancelled_synthesis_takes_back_its_proof(make_ui):
    # issue 10: the proof of a design that is then cancelled was shown; after
    # the cancel the panel and the scene are the session's again
    from tsstudio.panels.synthesis import SAMPLED_RUNNING

    ui = make_ui(mc_runs=200_000, samples=20_000)
    ui.synthesis.run.value = True
    wait_for(lambda: SAMPLED_RUNNING in ui.synthesis.results.content, timeout=60)
    assert ui.da.meshes_drawn >= 1  # the solved DA, drawn early
    ui.synthesis.cancel.value = True  # a click
    wait_for(lambda: not ui.compute.jobs.busy(), timeout=60)
    assert ui.session.design is None
    assert SAMPLED_RUNNING not in ui.synthesis.results.content
    assert "certified" not in ui.synthesis.results.content
    assert "projection" not in ui.da.handles  # the unaccepted DA is gone
    assert ("Synthesis cancelled", "nothing changed", "yellow") in ui.client.notes


def test_the_proof_of_a_lowered_level_says_why_it_came_again():
    # browser walk: the repair loop (§5.3) proves a lower eta again; the panel's
    # interim text says so instead of changing eta silently
    from tsstudio.panels.synthesis import SAMPLED_RUNNING, describe_proof
    from tsstudio.presets import get_preset
    from tsstudio.synthesis import pipeline

    spec = get_preset("textbook/alg-3.2.1").spec.replace(mc_runs=100, samples=5_000)
    told = []
    pipeline.synthesize(spec, on_proof=lambda d, pr: told.append((d, pr)))
    first = describe_proof(*told[0])
    assert first.startswith("⏳ **no proof** up to the design's η")
    assert SAMPLED_RUNNING in first and "counterexample above it" not in first
    assert len(told) >= 2  # lowered at least once
    d, pr = told[-1]
    text = describe_proof(d, pr)
    assert f"η = {d.eta:.4g}: the sampled checks found a counterexample" in text
    assert "lowered to" in text


def test_the_time_slider_ends_on_a_round_time():
    # an optimised trajectory ended at 36.710992 s and the slider showed it so
    from tsstudio.panels.playback import slider_end

    assert slider_end(36.710992) == 36.72
    assert slider_end(20.0) == 20.0 and slider_end(19.999999999999) == 20.0
    for t in np.random.default_rng(1).uniform(0.0, 600.0, 200):
        end = slider_end(t)
        assert t - 1e-9 <= end < t + 0.01 and abs(end * 100 - round(end * 100)) < 1e-6


def test_synthesis_co_designs_one_linear_gain(make_ui):
    """The gains dropdown's "one linear F" (Sec. 12.3): Run gives a certified
    design whose vertices share one gain; the spec keeps the choice."""
    ui = make_ui("textbook/ex-2.2.3", mc_runs=50, samples=5_000)
    ui.synthesis.gains.value = "co-design one linear F (Sec. 12.3)"
    ui.synthesis.run.value = True
    wait_for(lambda: ui.session.design is not None and not ui.compute.jobs.busy())
    wait_for(lambda: "**certified**" in ui.synthesis.results.content)
    assert ui.session.spec.gains == "linear"
    F = np.asarray(ui.session.design.gains)
    assert F.shape[0] == 2 and np.array_equal(F[0], F[1])
    assert F[0, 0] == pytest.approx([-3.07, -5.61], abs=0.01)
