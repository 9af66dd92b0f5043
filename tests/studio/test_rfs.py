"""Recurrent fuzzy systems (2.1)-(2.4) and the switched RFS (5.7)-(5.10)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from tsstudio.errors import SpecError
from tsstudio.model.rfs import (
    Condition,
    Partition,
    Rule,
    RuleBase,
    check_conditions,
    example_2_1_1,
    interpolation_order,
)

V = Partition.rectangular("v", ("Z", "S", "L"), (0.0, 70.0))
X = Partition("x", ("S", "L"), (801.0, 3750.0))
MODES = ("f1", "f2", "f3", "f4")
TABLE = {
    "f1": ["f2", "f3", "f2", "f3", "f2", "f1"],
    "f2": ["f4", "f3", "f2", "f3", "f2", "f3"],
    "f3": ["f2", "f3", "f2", "f3", "f2", "f1"],
    "f4": ["f4", "f3", "f4", "f3", "f4", "f3"],
}


def small_base(weights: dict[int, float] | None = None) -> RuleBase:
    rb = RuleBase.from_table(MODES, (V, X), TABLE)
    if not weights:
        return rb
    rows = rb.rows()
    for i, w in weights.items():
        rows[i][-1] = str(w)
    return RuleBase.from_rows(MODES, (V, X), rows)


def test_trapezoid_values_at_the_core_points():
    p = Partition("z", ("N", "M", "P"), (-2.0, -1.0, 1.0, 3.0))
    mu = p.memberships(np.array([-5.0, -2.0, -1.5, -1.0, 0.0, 1.0, 2.0, 3.0, 9.0]))
    want = np.array(
        [
            [1, 0, 0],
            [1, 0, 0],
            [0.5, 0.5, 0],
            [0, 1, 0],
            [0, 1, 0],
            [0, 1, 0],
            [0, 0.5, 0.5],
            [0, 0, 1],
            [0, 0, 1],
        ]
    )
    np.testing.assert_allclose(mu, want, atol=1e-15)
    np.testing.assert_allclose(p.centres(), [-2.0, 0.0, 3.0])
    assert p.support("M") == (-2.0, 3.0) and p.core("M") == (-1.0, 1.0)


def test_triangles_peak_at_their_points():
    p = Partition.triangles("t", ("a", "b", "c"), (0.0, 1.0, 3.0))
    assert p.cores == (0.0, 1.0, 1.0, 3.0)
    np.testing.assert_allclose(
        p.memberships(np.array([0.0, 0.5, 1.0, 2.0, 3.0])),
        [[1, 0, 0], [0.5, 0.5, 0], [0, 1, 0], [0, 0.5, 0.5], [0, 0, 1]],
    )
    np.testing.assert_allclose(p.centres(), [0.0, 1.0, 3.0])


def test_rectangular_end_terms_are_closed():
    """v = 0 is Z and v = v_max is L (Sec. 7.3): strict conditions at the range ends."""
    mu = V.memberships(np.array([-1.0, 0.0, 1e-12, 35.0, 70.0 - 1e-12, 70.0, 80.0]))
    np.testing.assert_array_equal(
        mu,
        [[1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1]],
    )


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-50, 50), min_size=2, max_size=8),
    st.lists(st.floats(-100, 100), min_size=1, max_size=40),
)
def test_memberships_nonnegative_and_sum_to_one(raw, values):
    cores = sorted(raw)
    if len(cores) % 2:
        cores = cores[:-1]
    k = len(cores) // 2 + 1
    try:
        p = Partition("z", tuple(f"t{i}" for i in range(k)), tuple(cores))
    except SpecError as exc:  # the one refused shape: a singleton middle term
        assert "singleton" in str(exc)
        assume(False)
    mu = p.memberships(np.array(values))
    assert mu.shape == (len(values), k)
    assert np.all(mu >= -1e-15)
    np.testing.assert_allclose(mu.sum(axis=1), 1.0, atol=1e-12)


def test_partition_refuses_bad_cores():
    with pytest.raises(SpecError, match="2\\(k-1\\) = 2 core points, got 3"):
        Partition("x", ("S", "L"), (1.0, 2.0, 3.0))
    with pytest.raises(SpecError, match="nondecreasing, s_2 = 1.0 < s_1 = 2.0"):
        Partition("x", ("S", "L"), (2.0, 1.0))
    with pytest.raises(SpecError, match="singleton"):
        Partition("x", ("a", "b", "c"), (1.0, 1.0, 1.0, 1.0))
    with pytest.raises(SpecError, match="not distinct"):
        Partition("x", ("S", "S"), (1.0, 2.0))


def test_example_2_1_1_rule_2_2():
    rfs = example_2_1_1()
    assert rfs.next_terms(("small", "large"), ("on",)) == ("large", "small")
    # crisp form (2.4) at the cores reproduces the linguistic rule exactly
    np.testing.assert_allclose(
        rfs.step(np.array([0.0, 1.0]), np.array([1.0])), [[1.0, 0.0]]
    )
    np.testing.assert_allclose(
        rfs.step(np.array([0.0, 1.0]), np.array([0.0])), [[0.0, 1.0]]
    )
    # between the cores it interpolates: on toggles, 0.25 -> 0.75
    np.testing.assert_allclose(
        rfs.step(np.array([[0.25, 0.6], [0.25, 0.6]]), np.array([[1.0], [0.0]])),
        [[0.75, 0.4], [0.25, 0.6]],
    )


def test_step_acc_like_rule_base_by_hand():
    rb = small_base()
    # f3 active, v = 35 (S), x = 2275.5 (half S, half L): [S,S] -> f2, [S,L] -> f3
    w = rb.step(rb.one_hot("f3"), np.array([35.0, 2275.5]))
    np.testing.assert_allclose(w, [[0, 0.5, 0.5, 0]])
    # from that blend, v reaches 0 (Z): f2 [Z,S] -> f4, f3 [Z,S] -> f2, both [Z,L] -> f3
    w2 = rb.step(w, np.array([0.0, 2275.5]))
    np.testing.assert_allclose(w2, [[0, 0.25, 0.5, 0.25]])


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(0, 1), min_size=4, max_size=4).filter(lambda w: sum(w) > 1e-3),
    st.floats(-10, 80),
    st.floats(0, 5000),
    st.lists(st.floats(0.1, 10), min_size=3, max_size=3),
)
def test_step_stays_on_the_simplex(w, v, x, weights):
    w0 = np.array(w) / sum(w)
    for rb in (
        small_base(),
        small_base({0: weights[0], 7: weights[1], 20: weights[2]}),
    ):
        w1 = rb.step(w0, np.array([v, x]))
        assert w1.shape == (1, 4)
        assert np.all(w1 >= 0)
        np.testing.assert_allclose(w1.sum(), 1.0, atol=1e-12)


def test_crisp_inputs_give_a_hard_switch():
    rb = small_base()
    for mode, (vt, xt) in itertools.product(MODES, itertools.product(V.terms, X.terms)):
        v = {"Z": 0.0, "S": 30.0, "L": 70.0}[vt]
        x = {"S": 500.0, "L": 4000.0}[xt]
        w = rb.step(rb.one_hot(mode), np.array([v, x]))
        want = rb.one_hot(rb.conclusion(mode, (vt, xt)))
        np.testing.assert_array_equal(w, want)


def test_step_is_vectorised_and_broadcasts():
    rb = small_base()
    u = np.array([[0.0, 500.0], [30.0, 2000.0], [70.0, 4000.0]])
    wb = rb.step(rb.one_hot("f1"), u)
    assert wb.shape == (3, 4)
    for i in range(3):
        np.testing.assert_allclose(wb[i], rb.step(rb.one_hot("f1"), u[i])[0])


def test_rule_weights_change_the_interpolation_5_10():
    # f3 with [S,S] -> f2 (row index 14) weighted 3: the f2 share grows from 1/2 to 3/4
    rb = small_base({14: 3.0})
    w = rb.step(rb.one_hot("f3"), np.array([35.0, 2275.5]))
    np.testing.assert_allclose(w, [[0, 0.75, 0.25, 0]])


def test_rows_round_trip():
    rb = small_base({3: 2.5})
    assert rb.rows()[3] == ["f1", "S", "L", "f3", "2.5"]
    assert rb.header() == ["mode", "v", "x", "then", "weight"]
    again = RuleBase.from_rows(MODES, (V, X), rb.rows())
    assert again.rules == rb.rules


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda rows: rows[2].__setitem__(0, "f9"),
            "row 3, cell 1 \\(mode\\): unknown mode 'f9'",
        ),
        (
            lambda rows: rows[4].__setitem__(2, "M"),
            "row 5, cell 3 \\(x\\): unknown term 'M'",
        ),
        (
            lambda rows: rows[0].__setitem__(3, "g"),
            "row 1, cell 4 \\(then\\): unknown mode 'g'",
        ),
        (
            lambda rows: rows[6].__setitem__(4, "0"),
            "row 7, cell 5 \\(weight\\): weight must be",
        ),
        (
            lambda rows: rows[6].__setitem__(4, "-1"),
            "row 7, cell 5 \\(weight\\): weight must be",
        ),
        (
            lambda rows: rows[6].__setitem__(4, "abc"),
            "row 7, cell 5 \\(weight\\): not a number",
        ),
        (
            lambda rows: rows[1].__delitem__(slice(1, 3)),
            "row 2: 3 cells, expected 4 or 5",
        ),
        (lambda rows: rows[1].extend(["1", "x"]), "row 2: 7 cells"),
        (lambda rows: rows.__setitem__(1, list(rows[0])), "row 2: duplicates row 1"),
        (
            lambda rows: rows.pop(5),
            "1 combination\\(s\\) have no rule: f1 with \\[L, L\\]",
        ),
    ],
)
def test_bad_rows_name_row_and_cell(edit, message):
    rows = small_base().rows()
    rows = [list(r) for r in rows]
    edit(rows)
    with pytest.raises(SpecError, match=message):
        RuleBase.from_rows(MODES, (V, X), rows)


def test_bad_rule_objects_name_the_rule():
    rb = small_base()
    rules = list(rb.rules)
    rules[3] = type(rules[3])("f1", ("S", "L"), "f3", weight=2.0)
    rules[4] = rules[3]
    with pytest.raises(SpecError, match="rule 5 \\(f1 with \\[S, L\\] -> f3\\)"):
        RuleBase(MODES, (V, X), tuple(rules))
    # the Rule itself refuses a bad weight (review item 9: no bare ValueError)
    with pytest.raises(
        SpecError, match="rule \\(f1 with \\[S, L\\] -> f3\\): weight 0.0 outside"
    ):
        Rule("f1", ("S", "L"), "f3", weight=0.0)
    with pytest.raises(SpecError, match="weight 'x' is not a number"):
        Rule("f1", ("S", "L"), "f3", weight="x")  # type: ignore[arg-type]
    with pytest.raises(SpecError, match="terms must be a sequence of input terms"):
        Rule("f1", "SL", "f3")  # type: ignore[arg-type]


def test_a_string_of_terms_is_refused_not_split():
    """Review item 9: Partition("u", "SL", ...) used to become terms S and L."""
    with pytest.raises(SpecError, match="partition 'u': terms must be a sequence"):
        Partition("u", "SL", (0.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(SpecError, match="partition 'u': cores must be numbers"):
        Partition("u", ("S", "L"), ("a", 1.0))  # type: ignore[arg-type]


def test_check_conditions_acc_partitions_hold():
    # Sec. 7.3: x-terms over the hysteresis band [801, 3750]; v-terms strict at 0 and 70
    x_conds = [
        Condition("S", allowed=(-np.inf, 3750.0), forced=(-np.inf, 801.0), label="f2"),
        Condition("L", allowed=(801.0, np.inf), forced=(3750.0, np.inf), label="f3"),
    ]
    v_conds = [
        Condition("Z", allowed=(-np.inf, 0.0), strict=True),
        Condition("L", allowed=(70.0, np.inf), strict=True),
    ]
    assert check_conditions(X, x_conds) == []
    assert check_conditions(V, v_conds) == []


def test_check_conditions_reports_each_rule():
    x_conds = [
        Condition("S", allowed=(-np.inf, 3750.0), forced=(-np.inf, 801.0)),
    ]
    wide = Partition("x", ("S", "L"), (801.0, 4000.0))
    msgs = check_conditions(wide, x_conds)
    assert len(msgs) == 1 and msgs[0].startswith("Def. 5.3.1 rule 1: term 'S'")
    late = Partition("x", ("S", "L"), (700.0, 3750.0))
    msgs = check_conditions(late, x_conds)
    assert len(msgs) == 1 and msgs[0].startswith("Def. 5.3.1 rule 2: term 'S'")
    ramp_v = Partition("v", ("Z", "S", "L"), (0.0, 1.0, 69.0, 70.0))
    msgs = check_conditions(
        ramp_v, [Condition("Z", allowed=(-np.inf, 0.0), strict=True)]
    )
    assert any(m.startswith("Def. 5.3.2: term 'Z'") for m in msgs)
    assert check_conditions(X, [Condition("Q", allowed=(0.0, 1.0))])[0].endswith(
        "known terms: S, L"
    )


def test_rule_3_interpolation_order_on_a_run():
    """Def. 5.3.1 rule 3 checked on a run (it depends on how the inputs move, not
    on one Partition): a two-mode exchange passes, a chain a -> b -> c in one
    step is reported, both readings."""
    s = Partition("s", ("lo", "hi"), (0.0, 1.0))
    two = RuleBase.from_rows(
        ("a", "b"),
        (s,),
        [["a", "lo", "a"], ["a", "hi", "b"], ["b", "lo", "a"], ["b", "hi", "b"]],
    )
    u = np.linspace(0.0, 1.2, 13)[:, None]  # s rises through the fuzzy zone
    w = [np.array([1.0, 0.0])]
    for k in range(1, len(u)):
        w.append(two.step(w[-1], u[k])[0])
    W = np.array(w)
    assert 0.0 < W[5, 1] < 1.0 and W[-1, 1] == pytest.approx(1.0)
    assert interpolation_order(two, W, u) == []
    assert interpolation_order(two, W, u, strict=True) == []
    # flows sum to the step
    np.testing.assert_allclose(two.flows(W[:-1], u[1:]).sum(axis=1), W[1:])
    three = RuleBase.from_rows(
        ("a", "b", "c"),
        (s,),
        [
            ["a", "lo", "a"],
            ["a", "hi", "b"],
            ["b", "lo", "b"],
            ["b", "hi", "c"],
            ["c", "lo", "c"],
            ["c", "hi", "c"],
        ],
    )
    W3 = np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.25, 0.5, 0.25]])
    U3 = np.array([[0.5], [0.5], [0.5]])
    np.testing.assert_allclose(three.step(W3[0], U3[1])[0], W3[1])
    np.testing.assert_allclose(three.step(W3[1], U3[2])[0], W3[2])
    msgs = interpolation_order(three, W3, U3, times=np.array([0.0, 0.1, 0.2]))
    assert msgs == [
        "Def. 5.3.1 rule 3: mode 'b' gives weight away while an interpolation "
        "towards it runs at 1 samples, the first at t = 0.2"
    ]
    with pytest.raises(SpecError, match=r"w: expected \(K, 3\) weights"):
        interpolation_order(three, W3[:, :2], U3)
    with pytest.raises(SpecError, match="u: expected 3 rows"):
        interpolation_order(three, W3, U3[:2])
