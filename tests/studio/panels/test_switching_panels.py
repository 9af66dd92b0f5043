"""Issue 11 in the studio, headless: nested levels in the scene, the switching
timeline, the rule-base table, the car-distance scene."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import wait_for
from tsstudio.compute import LevelRow, TracePlots, level_rows
from tsstudio.errors import SpecError
from tsstudio.panels import plots, switching
from tsstudio.panels.verdict import BADGE
from tsstudio.scene.cars import ROAD_LENGTH, CarsView, label_text
from tsstudio.scene.da import DAScene
from tsstudio.scene.nested import ACTIVE_OPACITY, IDLE_OPACITY, NestedScene
from tsstudio.session import rules_rows


@pytest.fixture(scope="module")
def two_designs():
    """The textbook example (Alg. 3.2.1 settings, gains co-designed) at alpha
    1.5 and 3 (outer, inner)."""
    from tsstudio.presets import get_preset
    from tsstudio.synthesis.pipeline import synthesize

    spec = get_preset("textbook/alg-3.2.1").spec.replace(
        mc_runs=20, samples=2000, gains="co-design"
    )
    slow = synthesize(spec.replace(alpha=1.5))
    fast = synthesize(spec.replace(alpha=3.0))
    return fast, slow


class _Levels:
    """A nested result as ``level_rows`` reads it (index 0 = innermost)."""

    def __init__(self, levels):
        self.levels = levels
        self.nesting_margins = (0.1,)
        self.verdict = "certified"


def test_levels_are_separate_meshes_coloured_by_verdict(server, two_designs):
    fast, slow = two_designs
    da = DAScene(server.scene)
    da.draw(slow, None)
    scene = NestedScene(server.scene, da)
    levels = [
        (fast.P, fast.eta, "q = 1", "certified"),
        (slow.P, slow.eta, "q = 2", "refuted"),
    ]
    scene.draw(levels)
    assert len(scene.meshes) == 2 and len(scene.outlines) == 2
    assert scene.meshes[0].color == (40, 170, 80)  # certified: green
    assert scene.meshes[1].color == (215, 50, 50)  # refuted: red
    assert all(m.opacity == IDLE_OPACITY for m in scene.meshes)
    assert da.handles["projection"].visible is False  # the levels replace it
    assert da.handles["section"].visible is False
    # the outer level is drawn on the DA view's scale: its half-extents are 1
    outer = np.abs(scene.meshes[1].vertices).max(axis=0)
    np.testing.assert_allclose(outer, 1.0, atol=0.02)
    inner = np.abs(scene.meshes[0].vertices).max(axis=0)
    assert np.all(inner < outer)  # alpha 3 is the smaller set here
    assert scene.labels[0].text == "q = 1: certified"
    scene.highlight(0)
    assert scene.meshes[0].opacity == ACTIVE_OPACITY
    assert scene.outlines[0].visible and not scene.outlines[1].visible
    scene.highlight(1)
    assert scene.meshes[0].opacity == IDLE_OPACITY
    assert scene.meshes[1].opacity == ACTIVE_OPACITY
    assert scene.outlines[1].visible and not scene.outlines[0].visible
    scene.highlight(-1)  # outside every level: none highlighted
    assert not any(o.visible for o in scene.outlines)
    scene.clear()
    assert scene.meshes == [] and scene.levels == ()


def test_level_table_has_a_badge_per_level(two_designs):
    fast, slow = two_designs
    rows = level_rows(_Levels((fast, slow)))
    assert [r.name for r in rows] == ["q = 1 (α = 3)", "q = 2 (α = 1.5)"]
    assert isinstance(rows[0], LevelRow) and rows[0].eta == pytest.approx(fast.eta)
    text = switching.describe_levels(rows, _Levels((fast, slow)))
    lines = [ln for ln in text.splitlines() if ln.startswith("| q = ")]
    assert len(lines) == 2
    word = fast.verification.verdict
    assert lines[0].endswith(f"{BADGE[word]} {word} |")
    assert f"{slow.det_Q:.4g}" in lines[1]
    assert "nesting margins" in text and "0.1" in text
    assert switching.active_text(rows, 1) == (
        "active level: **q = 2 (α = 1.5)** (index 1)"
    )
    assert "none" in switching.active_text(rows, -1)


def _plots(mode, blend):
    t = np.linspace(0.0, 1.0, 5)
    z = np.zeros(5)
    return TracePlots(
        t=t,
        states=np.zeros((5, 1)),
        names=("x1",),
        units=("",),
        u=z,
        v=z,
        udot=z,
        u_upper=z + 1,
        u_lower=z - 1,
        input_unit="",
        level=z,
        c=None,
        mode=mode,
        blend=blend,
        mode_names=("C1", "C2"),
    )


def test_switching_timeline_beside_response_and_rate(server):
    panel = plots.build(server.gui)
    mode = np.array([1, 1, 0, 0, 0], dtype=float)
    blend = np.array([[0, 1], [0, 1], [0.5, 0.5], [1, 0], [1, 0]], dtype=float)
    plots.show(server.gui, panel, _plots(mode, blend))
    assert {"states", "input", "rate", "level", "mode", "blend"} <= set(panel.plots)
    assert panel.tabs["mode"] is panel.tabs["blend"]
    assert panel.tabs["mode"] is not panel.tabs["states"]
    np.testing.assert_array_equal(panel.plots["mode"].data[1], mode)
    np.testing.assert_array_equal(panel.plots["blend"].data[1], blend[:, 0])
    assert [s["label"] for s in panel.plots["blend"].series[1:]] == ["w C1", "w C2"]
    assert not any(h.visible for h in panel.hints)
    # a run without switching: no timeline, the Switching tab keeps its hint
    plots.show(server.gui, panel, _plots(None, None))
    assert "mode" not in panel.plots and "blend" not in panel.plots
    assert [h.visible for h in panel.hints] == [False, False, True]


def test_rule_lines_parse_to_rows_and_name_a_bad_line():
    rows = rules_rows("# comment\nf1 | Z S -> f2 | 1.0\n\nf2 | P L -> f1\n")
    assert rows == [["f1", "Z", "S", "f2", "1.0"], ["f2", "P", "L", "f1", "1.0"]]
    with pytest.raises(SpecError, match=r"rule line 2 'f2 \| Z S f1'"):
        rules_rows("f1 | Z S -> f2 | 1.0\nf2 | Z S f1")
    with pytest.raises(SpecError, match="no rules"):
        rules_rows("\n# nothing\n")


def test_cars_scene_places_the_leader_and_labels_the_mode(server):
    cars = CarsView(server.scene)
    cars.fit(4000.0)  # the run's largest distance: 90 % of the road
    cars.show(4000.0, "f1")
    assert cars.cars["leader"].position == pytest.approx((0.9 * ROAD_LENGTH, 0, 0))
    cars.show(32.5, "follow")
    assert cars.cars["leader"].position[0] == pytest.approx(
        0.9 * ROAD_LENGTH * 32.5 / 4000.0
    )
    assert cars.cars["follower"].position == pytest.approx((0.0, 0.0, 0.0))
    assert cars.label.text == "distance 32.5 m · mode: follow"
    assert label_text(3.0, "") == "distance 3.0 m · mode: —"
    cars.remove()


def test_nested_synthesis_in_the_studio_shows_each_level(make_ui):
    from tsstudio.synthesis.nested import LevelSpec, NestedSpec

    ui = make_ui("textbook/alg-3.2.1", mc_runs=20, samples=2000)
    s = ui.session
    s.structured = NestedSpec(
        outer=s.spec, inner=(LevelSpec(alpha=3.0, uod_search={"x1": (0.4, 1.6)}),)
    )
    ui.build()
    assert ui.levels is not None and "no levels yet" in ui.levels.table.content
    ui.synthesis.run.value = True
    wait_for(lambda: s.design is not None and not ui.compute.jobs.busy(), timeout=120)
    wait_for(lambda: any(n[0].startswith("Synthesis") for n in ui.client.notes))
    sw = s.switched
    assert sw is not None and len(sw.levels) == 2
    assert s.design is sw.levels[-1]  # the single-design panels show the outer
    rows = [
        ln for ln in ui.levels.table.content.splitlines() if ln.startswith("| q = ")
    ]
    assert len(rows) == 2
    for ln, d in zip(rows, sw.levels, strict=True):
        word = d.verification.verdict
        assert ln.endswith(f"{BADGE[word]} {word} |")
        # each level's own UoD (the inner one searched in [0.4, 1.6])
        lo, hi = d.uod["x1"]
        assert f"| ∣x1∣ <= {hi:.4g} |" in ln and lo == -hi
    assert "| q = 1 (α = 3) |" in ui.synthesis.results.content
    assert len(ui.nested.meshes) == 2
    assert ui.nested.labels[1].text.startswith("q = 2 (α = 0)")


def test_nested_run_moves_the_active_level_inwards(make_ui):
    from tsstudio.synthesis.nested import LevelSpec, NestedSpec

    ui = make_ui("textbook/alg-3.2.1", mc_runs=20, samples=2000)
    s = ui.session
    s.structured = NestedSpec(outer=s.spec, inner=(LevelSpec(alpha=3.0),))
    ui.build()
    ui.synthesis.run.value = True
    wait_for(lambda: s.design is not None and not ui.compute.jobs.busy(), timeout=120)
    wait_for(lambda: any(n[0].startswith("Synthesis") for n in ui.client.notes))
    ui.player.speed = 0.0  # hold the animation: frames are shown by seek
    ui.sim.start.value = "inside the DA"
    ui.sim.t_end.value = 4.0
    ui.sim.run.value = True
    wait_for(lambda: s.trace is not None and not ui.compute.jobs.busy(), timeout=120)
    wait_for(lambda: "mode" in ui.plots)
    tr = s.trace
    assert tr.mode is not None and tr.mode[0] == 1  # starts in the outer level only
    assert tr.mode[-1] == 0 and tr.switches[0][1:] == (1, 0)  # then goes inwards
    assert tr.mode_names == ("q = 1 (α = 3)", "q = 2 (α = 0)")
    np.testing.assert_array_equal(ui.plots["mode"].data[1], tr.mode.astype(float))
    ui.player.playing = False
    ui.player.seek(0.0)
    assert ui.nested.active == 1 and ui.nested.outlines[1].visible
    assert "q = 2 (α = 0)" in ui.levels.active.content
    ui.player.seek(float(tr.t[-1]))
    assert ui.nested.active == 0 and ui.nested.meshes[0].opacity == ACTIVE_OPACITY
    assert "q = 1 (α = 3)" in ui.levels.active.content
    # the switched run's own verdict: every switch against Thm 4.3.1
    assert s.trace_checks == []
    assert ui.levels.checks.content.startswith(
        f"switches: ✔ all {len(tr.switches)} hold"
    )
    # smoothing on (bridged ramps, Thm 5.2.1): weights between 0 and 1
    assert ui.levels.smoothing.value == 0.0  # hard switching by default
    hard = float(np.max(np.abs(np.diff(tr.v[:, 0]))))
    ui.levels.smoothing.value = 0.3
    assert s.smoothing_dt == 0.3
    ui.sim.run.value = True
    wait_for(lambda: s.trace is not tr and not ui.compute.jobs.busy(), timeout=120)
    soft = s.trace
    assert soft.blend is not None
    assert np.any((soft.blend > 0.05) & (soft.blend < 0.95))
    assert float(np.max(np.abs(np.diff(soft.v[:, 0])))) < hard


def _rule_base():
    from tsstudio.model.rfs import Partition, Rule, RuleBase

    e = Partition("e", ("Z", "L"), (0.1, 0.2))
    rules = [
        Rule("f1", ("Z",), "f1"),
        Rule("f1", ("L",), "f2", 0.5),
        Rule("f2", ("Z",), "f1"),
        Rule("f2", ("L",), "f2"),
    ]
    return RuleBase(("f1", "f2"), (e,), tuple(rules), title="test")


def test_rule_table_edit_apply_and_a_malformed_rule(make_ui):
    from tsstudio.panels import rules

    ui = make_ui("textbook/alg-3.2.1")
    ui.session.rule_base = _rule_base()
    ui.build()
    h = ui.rules
    assert h is not None
    table = h.table.content.splitlines()
    assert table[0] == "| mode | e | → next mode | weight |"
    assert table[3] == "| f1 | L | f2 | 0.5 |"
    assert h.text.value.splitlines()[1] == "f1 | L -> f2 | 0.5"
    # edit: f2 with L goes back to f1, weight 2
    h.text.value = h.text.value.replace("f2 | L -> f2 | 1", "f2 | L -> f1 | 2")
    h.apply.value = True
    rb = ui.session.rule_base
    assert rb.rules[3].then == "f1" and rb.rules[3].weight == 2.0
    assert rb.title == "test"
    assert h.status.content == "4 rules applied"
    assert "| f2 | L | f1 | 2 |" in h.table.content
    # a malformed rule: an unknown term in row 2 (line 3 after a comment)
    bad = "# edited\n" + h.text.value.replace("f1 | L -> f2", "f1 | X -> f2")
    h.text.value = bad
    h.apply.value = True
    assert ui.session.rule_base is rb  # the old rule base stays active
    assert h.text.value == bad  # nothing typed is lost
    assert "row 2" in h.status.content and "line 3 of the text" in h.status.content
    assert "'X'" in h.status.content or "X" in h.status.content
    assert ui.client.notes[-1][0] == "Invalid rule"
    assert rules.rows_text(rb).count("\n") == 3


def test_no_rule_base_no_rules_panel(make_ui):
    ui = make_ui("textbook/alg-3.2.1")
    assert ui.rules is None and ui.levels is None


def test_acc_scenes_run_and_play_in_the_car_scene(make_ui):
    ui = make_ui()
    assert "acc/automaton" in ui.plant.preset.options
    ui.plant.preset.value = "acc/rfs"
    s = ui.session
    assert s.acc == "rfs" and ui.cars is not None and ui.pendulum is None
    assert "a reconstruction" in ui.plant.info.content
    assert "| f1 → f2 | x <= 801 |" in ui.plant.info.content
    assert ui.rules is not None and len(s.rule_base.rules) == 24
    ui.sim.t_end.value = 600.0
    ui.sim.run.value = True
    wait_for(lambda: s.trace is not None and not ui.compute.jobs.busy(), timeout=60)
    wait_for(lambda: "ε-region" in ui.sim.result.content)
    tr = s.trace
    assert tr.blend is not None and tr.blend.shape == (len(tr.t), 4)
    assert {"mode", "blend", "states", "input"} <= set(ui.plots)
    assert ui.plots["states"].series[1]["label"] == "x [m]"
    ui.player.playing = False
    ui.player.seek(300.0)
    k = ui.player.frame
    assert ui.cars.distance == pytest.approx(tr.x[k, 0])
    assert ui.cars.label.text == label_text(tr.x[k, 0], tr.mode_names[tr.mode[k]])
    rfs_max = float(np.max(np.abs(tr.u)))
    assert f"max |v_r'| = **{rfs_max:.3g} m/s²**" in ui.sim.result.content
    # the automaton: its own run (no rule base), same scene
    ui.plant.preset.value = "acc/automaton"
    assert s.acc == "automaton" and s.rule_base is None and ui.rules is None
    assert ui.sim.run.label == "Run automaton"
    ui.sim.t_end.value = 600.0
    ui.sim.run.value = True
    wait_for(lambda: s.trace is not None and not ui.compute.jobs.busy(), timeout=60)
    assert set(np.unique(s.trace.mode)) <= {0, 1, 2, 3}
    # back to a design preset: the cars go, the pendulum returns
    ui.plant.preset.value = "pendulum/exp-1"
    assert s.acc is None and ui.cars is None and ui.pendulum is not None


def test_da_scene_draws_a_two_state_design_flat(server):
    """Example 2.2.3 (no actuator, n = 2): the default axes (0, 1, 2) fall back to
    (x1, x2), the third axis flat; projection, section, UoD box, slabs, paths,
    overlay and markers are drawn without an IndexError."""
    from tsstudio.presets import get_preset
    from tsstudio.session import MCPaths
    from tsstudio.synthesis.pipeline import synthesize

    spec = get_preset("textbook/ex-2.2.3").spec
    d = synthesize(spec.replace(mc_runs=20, samples=2000))
    assert d.P.shape == (2, 2)
    da = DAScene(server.scene)
    assert da.options.axes == (0, 1, 2)
    x = np.zeros((5, 3, 2))
    x[:, :, 0] = np.linspace(1.0, 0.0, 5)[:, None]
    da.draw(d, MCPaths(x=x, ok=np.array([True, True, False])))
    assert da.axes == (0, 1)
    v = np.asarray(da.handles["projection"].vertices)
    # on the DA's scale the shadow's half-extents are 1 in x1 and x2, 0 in z
    np.testing.assert_allclose(np.max(np.abs(v[:, :2]), axis=0), 1.0, rtol=0.02)
    assert float(np.max(np.abs(v[:, 2]))) < 1e-5
    seg = np.asarray(da.handles["paths"].points)
    assert seg.shape[1:] == (2, 3) and float(np.max(np.abs(seg[:, :, 2]))) == 0.0
    assert "label2" not in da.handles  # two axis labels: x1, x2
    assert da.handles["label0"].text.startswith("x1")
    da.show_state(np.array([0.5, -0.2]))
    s = np.sqrt(np.diag(d.Q))
    np.testing.assert_allclose(da.marker.position, (0.5 / s[0], -0.2 / s[1], 0.0))
    da.overlay("A", d.P, d.eta, "same")
    assert "overlayA" in da.handles
    # a three-state view of another design on the same scene still gets 3 axes
    from tsstudio.scene.da import view_axes

    assert view_axes((0, 1, 2), 5) == (0, 1, 2)
    assert view_axes((3, 4, 9), 5) == (3, 4, 0)
    assert view_axes((0, 0, 1), 2) == (0, 1)


def test_two_state_preset_opens_synthesises_and_draws(make_ui):
    """The studio on Example 2.2.3 (n = 2): the View panel offers two axes, the
    synthesised design is drawn flat along the third, the marker follows."""
    ui = make_ui("textbook/ex-2.2.3", mc_runs=20, samples=2000)
    assert [a.value for a in ui.view.axes] == ["x1", "x2"]
    ui.synthesis.run.value = True
    s = ui.session
    wait_for(lambda: s.design is not None and not ui.compute.jobs.busy(), timeout=60)
    wait_for(lambda: ui.da.scale is not None and "projection" in ui.da.handles)
    assert ui.da.axes == (0, 1)
    v = np.asarray(ui.da.handles["projection"].vertices)
    assert float(np.max(np.abs(v[:, 2]))) < 1e-5
    # swapping the two axes is a valid pick (two different coordinates)
    ui.view.axes[0].value, ui.view.axes[1].value = "x2", "x1"
    assert ui.da.options.axes == (1, 0) and s.layout["axes"] == ["x2", "x1"]


def _exp3_rows_without_sigma2(text: str) -> str:
    """Every rule of Sigma1 that leads to Sigma2 made to stay in Sigma1."""
    out = []
    for line in text.splitlines():
        mode, rest = line.split("|", 1)
        if mode.strip() == "Sigma1" and "-> Sigma2 |" in rest:
            rest = rest.replace("-> Sigma2 |", "-> Sigma1 |")
        out.append(f"{mode}|{rest}")
    return "\n".join(out)


def test_exp3_rule_base_edited_in_the_rules_panel_changes_the_run(make_ui):
    """pendulum/exp-3: the Rules panel shows Table D.1 (rebuilt, exp3.rule_base),
    Apply goes through RuleBase.from_rows, Simulate runs run_exp3 with the edited
    rule base; a malformed rule is refused with the engine's message."""
    from tsstudio.setpoint.exp3 import MODES, mode_sequence, rule_base

    ui = make_ui("pendulum/exp-3")
    s = ui.session
    h = ui.rules
    default = rule_base()
    assert h is not None and s.rule_base is not None
    assert s.rule_base.rows() == default.rows()
    assert len(default.rules) == 60 and h.status.content == "60 rules active"
    assert h.table.content.splitlines()[0].startswith("| mode | u1 = |x_d'|")
    first = h.text.value.splitlines()[0]
    assert first == "Sigma1 | S S S -> Sigma1_check | 1"
    ui.synthesis.run.value = True
    wait_for(lambda: s.switched is not None and not ui.compute.jobs.busy(), timeout=240)
    ui.sim.run.value = True
    wait_for(lambda: s.trace is not None and not ui.compute.jobs.busy(), timeout=240)
    base = list(mode_sequence(s.trace))
    assert base[:2] == ["Sigma1", "Sigma2"] and "Sigma3" in base
    # the edit: Sigma1 never goes on to Sigma2 (so neither to Sigma3)
    h.text.value = _exp3_rows_without_sigma2(h.text.value)
    h.apply.value = True
    assert h.status.content == "60 rules applied"
    rb = s.rule_base
    assert rb.conclusion("Sigma1", ("S", "S", "M")) == "Sigma1"
    assert tuple(rb.modes) == MODES and not s.stale  # the design stays valid
    old = s.trace
    ui.sim.run.value = True
    wait_for(lambda: s.trace is not old and not ui.compute.jobs.busy(), timeout=240)
    edited = list(mode_sequence(s.trace))
    assert edited != base
    assert "Sigma2" not in edited and "Sigma3" not in edited
    # a malformed rule: an unknown term; the edited rule base stays active
    bad = h.text.value.replace("Sigma1 | S S S ->", "Sigma1 | S S X ->", 1)
    h.text.value = bad
    h.apply.value = True
    assert s.rule_base is rb and h.text.value == bad
    assert "row 1" in h.status.content and "X" in h.status.content
    assert "previous rule base stays active" in h.status.content
    assert ui.client.notes[-1][0] == "Invalid rule"


def test_nested_run_says_when_a_switch_has_no_bridge(make_ui, monkeypatch):
    """Smoothing with strict=False: a switch whose bridge (Thm 5.2.1) is not found
    runs a plain ramp (5.4); the Levels panel says so beside the run's verdict."""
    from tsstudio.setpoint import switching as sw_mod
    from tsstudio.synthesis.nested import LevelSpec, NestedSpec

    real = sw_mod.bridge_between

    def no_bridge(minus, plus, level=1.0, alpha=0.0, **kw):
        # a decay rate no bridge reaches: the LMIs are infeasible (a real result)
        return real(minus, plus, level=level, alpha=1e3, **kw)

    monkeypatch.setattr(sw_mod, "bridge_between", no_bridge)
    ui = make_ui("textbook/alg-3.2.1", mc_runs=20, samples=2000)
    s = ui.session
    s.structured = NestedSpec(outer=s.spec, inner=(LevelSpec(alpha=3.0),))
    ui.build()
    ui.synthesis.run.value = True
    wait_for(lambda: s.design is not None and not ui.compute.jobs.busy(), timeout=120)
    wait_for(lambda: any(n[0].startswith("Synthesis") for n in ui.client.notes))
    ui.sim.start.value = "inside the DA"
    ui.sim.t_end.value = 4.0
    ui.levels.smoothing.value = 0.3
    ui.sim.run.value = True
    wait_for(lambda: s.trace is not None and not ui.compute.jobs.busy(), timeout=120)
    assert s.trace.switches and s.trace.blend is not None
    assert len(s.trace_ramps) == 1, s.trace_ramps
    assert s.trace_ramps[0].startswith("q = 2 (α = 0) → q = 1 (α = 3) (infeasible,")
    wait_for(lambda: "no bridge" in ui.levels.checks.content)
    text = ui.levels.checks.content
    assert text.startswith("switches: ")  # the verdict, then the warning
    assert s.trace_ramps[0] in text and "plain ramp (5.4)" in text
    # hard switching again: no ramp, no warning
    ui.levels.smoothing.value = 0.0
    old = s.trace
    ui.sim.run.value = True
    wait_for(lambda: s.trace is not old and not ui.compute.jobs.busy(), timeout=120)
    assert s.trace_ramps == []
    wait_for(lambda: "no bridge" not in ui.levels.checks.content)


def test_switched_and_acc_projects_reopen_by_their_name(store):
    """A saved project of pendulum/exp-3 / acc/rfs reopens under its own name with
    the preset's structure from the registry (SwitchedSpec and exp-3's rule base;
    the ACC scene's kind and rule base)."""
    from tsstudio.session import Session, acc_kind
    from tsstudio.synthesis.design import DesignSpec

    assert acc_kind("acc/rfs") == "rfs" and acc_kind("acc/automaton") == "automaton"
    assert acc_kind("pendulum/exp-3") is None and acc_kind("no/such") is None
    s = Session("pendulum/exp-3", store=store)
    assert hasattr(s.structured, "lyapunov") and len(s.rule_base.rules) == 60
    s.save("exp3 project")
    a = Session("acc/rfs", store=store)
    a.save("car project")
    other = Session(store=store)
    other.open("exp3 project")
    assert other.name == "exp3 project" and other.preset == "pendulum/exp-3"
    assert hasattr(other.structured, "lyapunov") and other.acc is None
    assert len(other.rule_base.rules) == 60
    assert isinstance(other.spec, DesignSpec)  # the panels edit the base level
    assert other.structured.base == other.spec
    n = Session("textbook/table-4.1", store=store)
    n.update(samples=3000)
    n.save("nested project")
    other.open("nested project")
    assert isinstance(other.spec, DesignSpec) and other.spec.samples == 3000
    assert len(other.structured.inner) == 2 and other.structured.outer == other.spec
    other.open("car project")
    assert other.name == "car project" and other.acc == "rfs"
    assert other.structured is None and len(other.rule_base.rules) == 24


def test_a_uod_reads_symmetric_or_as_an_interval():
    import dataclasses

    from tsstudio.presets import get_preset
    from tsstudio.synthesis.pipeline import synthesize

    spec = get_preset("textbook/alg-3.2.1").spec.replace(mc_runs=0, samples=500)
    d = synthesize(spec, verify=False)
    assert d.uod_text() == ", ".join(f"|{k}| <= {v[1]:.4g}" for k, v in d.uod.items())
    skew = dataclasses.replace(d, uod={"x1": (-0.5, 1.25)})
    assert skew.uod_text() == "x1 in [-0.5, 1.25]"
    assert dataclasses.replace(d, uod={}).uod_text() == "-"
