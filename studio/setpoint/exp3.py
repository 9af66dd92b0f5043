"""Pendulum experiment III (Sec. 7.1.2, Fig. 7.4): switched RFS, multiple Lyapunov fns.

Four LQR controllers of Table 7.1 (``tsstudio.synthesis.switched``), three
Lyapunov functions (V1: Sigma^1, Sigma^2; V2: Sigma^2, Sigma^3; V3:
Sigma_check^4, Sigma_check^1; erratum P-6), five modes (the rows of Table
D.1): Sigma^1, Sigma^2, Sigma^3, Sigma_check^1, Sigma_check^4. The switched
RFS (5.7)-(5.10) with the inputs u1 = |x_d*'|, u2 = |x_d*' - x'|, u3 = |x_d* - x|
and the cores (7.8) proposes the next mode; a conclusion that changes the
active Lyapunov function (the "*" of Table D.1) waits until Thm 4.3.1 allows
it (x in the new DA, (4.9)), checked by ``MultipleLyapunovSwitching`` over the
three Lyapunov functions. GINA by Alg. 6.5.1 moves the temporary set point
along the sampled equilibrium line x* = [0, p, 0, 0] on the ACTIVE Lyapunov
function's DA. Every allowed switch is between two modes with a common P, so
smoothing needs no bridge (Cor. 5.2.1, (5.4)).

Reconstructions (docs/decisions.md §8.4), all labelled:

* the rule base: Table D.1's body is OCR-damaged; rebuilt from its readable
  structure (columns Sigma_check^4 .. Sigma^1, rows the 12 input combinations,
  "*" where the Lyapunov function changes), see :data:`TABLE_D1`;
* the integrator: xi' = (x - x_t) - leak xi, leak = 0 under Sigma_check^4 only
  (``synthesis.switched``); loop state [phi, x, x_dot, phi_dot, xi, u];
* the set points (Fig. 7.4 is a plot): :data:`EXP3_SCHEDULE`;
* (4.9)'s memory is reset when a new set-point task starts (Thm 4.3.1 is for
  one set point).

Why GINA is not ``setpoint.curve.CurveGovernor`` (docs/decisions.md §8.4 item
7): that class (through ``SegmentGovernor``) has ONE P for every equilibrium
and an x_d* fixed at construction, and starts each segment at x_r* of (6.13).
Here the active P_k changes with the Lyapunov function and x_d* moves on the
ramp; a new governor at such an event would re-reference x_t* by (6.13) with
the new P_k, i.e. move x_t* at the very sample where Thm 4.3.1 admitted V_k
about the old x_t*. The hook of :func:`run_exp3` therefore continues from the
current x_t* (its own short Alg. 6.5.1 on the line x* = p e_x, whose spacing
Delta_k is the closed form of Assumption 6.5.1 for a constant level).

Switch jumps (:func:`switch_jump_table`): ``switching.switch_jumps`` on v and
on u, at the switches whose window has a constant x_t* (a GINA step is not a
switch).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.model.rfs import Partition, RuleBase
from tsstudio.model.tsmodel import TSModel
from tsstudio.setpoint.governor import reference_equilibrium
from tsstudio.setpoint.switching import (
    MultipleLyapunovSwitching,
    Smoothing,
    check_switches,
)
from tsstudio.setpoint.switching import switch_jumps as _switch_jumps
from tsstudio.sim.loop import ClosedLoop
from tsstudio.sim.switched import simulate_switched
from tsstudio.sim.trace import Trace
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.solve import build_model
from tsstudio.synthesis.switched import (
    ControllerSpec,
    LyapunovSpec,
    SwitchedDesign,
    SwitchedSpec,
)

__all__ = [
    "CONTROLLER_OF",
    "EXP3",
    "EXP3_SCHEDULE",
    "Exp3Law",
    "Exp3Preset",
    "Exp3Run",
    "Exp3Scenario",
    "LYAPUNOV_OF",
    "MODES",
    "SetPointSchedule",
    "TABLE_D1",
    "exp3_spec",
    "lyapunov_check",
    "rfs_inputs",
    "SWITCH_WINDOW",
    "XI_WEIGHT",
    "rule_base",
    "run_exp3",
    "switch_jump_table",
    "switch_jumps",
]

MODES = ("Sigma1", "Sigma2", "Sigma3", "Sigma1_check", "Sigma4_check")
"""The subsystems of Table D.1 (its rows)."""
CONTROLLER_OF = (0, 1, 2, 0, 3)
"""Mode -> controller of Table 7.1 (Sigma_check^1 runs controller 1)."""
LYAPUNOV_OF: tuple[tuple[int, ...], ...] = ((0,), (0, 1), (1,), (2,), (2,))
"""Mode -> the Lyapunov functions (V1, V2, V3) that hold for it."""

_S1, _S2, _S3, _C1, _C4 = MODES
TABLE_D1: dict[str, tuple[str, ...]] = {
    # combinations [u1, u2, u3]: SSS SSM SSL SLS SLM SLL LSS LSM LSL LLS LLM LLL
    _S1: (_C1, _S2, _S2, _S1, _S2, _S2, _S1, _S2, _S2, _S1, _S2, _S2),
    _S2: (_S1, _S2, _S3, _S1, _S2, _S3, _S1, _S2, _S3, _S1, _S2, _S3),
    _S3: (_S2, _S2, _S3, _S2, _S2, _S3, _S2, _S2, _S3, _S2, _S2, _S3),
    _C1: (_C4, _S1, _S1, _C1, _S1, _S1, _C1, _S1, _S1, _C1, _S1, _S1),
    _C4: (_C4, _C1, _C1, _C4, _C1, _C1, _C1, _C1, _C1, _C1, _C1, _C1),
}
"""Table D.1 rebuilt (a RECONSTRUCTION: the printed body is OCR-damaged).

Read from the printed columns (Sigma_check^4, Sigma_check^1, Sigma^3, Sigma^2,
Sigma^1, right to left) where legible: u3 = M leads Sigma^1, Sigma^2, Sigma^3
to Sigma^2 (rule (D.1)); u3 = L leads Sigma^2 to Sigma^{3,*} and Sigma^1 to
Sigma^2 (Sigma^1 -> Sigma^3 passes through Sigma^2); u3 = S leads down the chain
Sigma^3 -> Sigma^2 -> Sigma^{1,*} and Sigma^1 -> Sigma_check^{1,*} (only with
[S, S, S]), Sigma_check^1 -> Sigma_check^4 (only with [S, S, S]); Sigma_check^1
goes back to Sigma^{1,*} when u3 is not S; Sigma_check^4 stays with [S, S, S]
and [S, L, S] and returns to Sigma_check^1 otherwise. Illegible cells follow the
pattern of their column. The stars (a change of Lyapunov function) are not
stored: the switching law applies Thm 4.3.1 to every such change."""


def rule_base() -> RuleBase:
    """The switched RFS of Exp. III: inputs (7.7) with cores (7.8), rules TABLE_D1."""
    inputs = (
        Partition.trapezoids("u1 = |x_d'|", ("S", "L"), (0.25, 0.5)),
        Partition.trapezoids("u2 = |x_d' - x'|", ("S", "L"), (0.005, 0.01)),
        Partition.trapezoids(
            "u3 = |x_d - x|", ("S", "M", "L"), (0.08, 0.16, 0.25, 0.5)
        ),
    )
    return RuleBase.from_table(
        MODES,
        inputs,
        TABLE_D1,
        title="Table D.1 (rebuilt)",
        note="A reconstruction: the body of Table D.1 is OCR-damaged; rebuilt from "
        "its structure (docs/decisions.md §8.4).",
    )


@dataclass(frozen=True, slots=True)
class SetPointSchedule:
    """Piecewise-linear desired cart position x_d*(t): segments (t0, t1, a, b).

    A segment with x_start != x_end is a ramp (a moving target); each segment is
    one set-point task (the memory of (4.9) restarts with it).
    """

    segments: tuple[tuple[float, float, float, float], ...]

    def __post_init__(self) -> None:
        if not self.segments:
            raise SpecError("schedule.segments: give at least one segment")
        t = 0.0
        for k, (t0, t1, _, _) in enumerate(self.segments):
            if abs(t0 - t) > 1e-12 or not t1 > t0:
                raise SpecError(
                    f"schedule.segments[{k}]: must start where the previous ends "
                    f"({t:g} s) and have t1 > t0, got ({t0:g}, {t1:g})"
                )
            t = t1

    @property
    def t_end(self) -> float:
        return self.segments[-1][1]

    def task(self, t: float) -> int:
        starts = [s[0] for s in self.segments]
        return max(0, min(bisect.bisect_right(starts, t) - 1, len(self.segments) - 1))

    def at(self, t: float) -> tuple[float, float]:
        """(x_d*, x_d*') at t."""
        t0, t1, a, b = self.segments[self.task(t)]
        rate = (b - a) / (t1 - t0)
        s = min(max(t, t0), t1)
        return a + rate * (s - t0), (rate if t0 <= t < t1 else 0.0)


EXP3_SCHEDULE = SetPointSchedule(
    (
        (0.0, 12.0, 0.25, 0.25),
        (12.0, 18.0, 0.25, 0.15),
        (18.0, 24.0, 0.15, 0.15),
        (24.0, 44.0, -0.3, -0.3),
    )
)
"""Fig. 7.4 rebuilt (a RECONSTRUCTION): x_d* = 0.25 m from rest at 0, a ramp to
0.15 m during 12-18 s (-1/60 m/s, the moving second set point), -0.3 m at 24 s
(the third: a 0.45 m step, large enough for u3 = L and so Sigma^3 / V2), end at
44 s. The thesis's third set point saturates the input; here GINA on the small
common DAs keeps |u| near 2.2 V (docs/decisions.md §8.4)."""


@dataclass(frozen=True, slots=True)
class Exp3Scenario:
    """The run: schedule, integration step, governor/law period, smoothing."""

    schedule: SetPointSchedule = EXP3_SCHEDULE
    dt: float = 2e-3
    sample_time: float = 0.01
    iterations: int = 20
    """Alg. 6.5.1 inner iterations per sample (curve points advanced at most)."""
    smoothing: float | None = 0.1
    """delta_t of the ramps (5.4) in s, or None for hard switching."""
    initial_mode: int = 0
    record_dt: float | None = None
    method: str = "rk4"
    """``simulate_batch``'s integrator: "rk4" (dt within the RK4 region of the
    actuator, tau dt <= 2.78) or "exact-actuator" (dt up to the plant step)."""

    def __post_init__(self) -> None:
        if not 0 < self.dt <= 0.01:
            raise SpecError(f"scenario.dt = {self.dt:g} s: must be in (0, 0.01] s")
        if not self.sample_time >= self.dt:
            raise SpecError("scenario.sample_time must be >= scenario.dt")
        if self.smoothing is not None and not self.smoothing > 0:
            raise SpecError("scenario.smoothing: a delta_t > 0 s or None")
        if not 0 <= self.initial_mode < len(MODES):
            raise SpecError(f"scenario.initial_mode: 0..{len(MODES) - 1}")


def exp3_spec(base: DesignSpec, leak: float = 15.0) -> SwitchedSpec:
    """Table 7.1's controllers and V1, V2, V3 on a base spec (u_max 12 V etc.).

    alpha (reconstructions; the thesis gives none for Exp. III; docs/decisions.md
    §8.4 item 3): 0.1 1/s for V1 and V2, 0.05 1/s for V3 (0.5 is infeasible for
    V2 and V3). ``leak``: the integrator's leak where the controller ignores
    xi (§8.4 item 2).
    """
    ctrls = (
        ControllerSpec(
            "Sigma1",
            np.diag([51470.0, 71160.0, 0.0, 0.0]),
            note="Q_LQR,1: position error oriented",
        ),
        ControllerSpec(
            "Sigma2",
            np.diag([67680.0, 24770.0, 0.0, 0.0]),
            note="Q_LQR,2: angle error oriented",
        ),
        ControllerSpec(
            "Sigma3", np.diag([60125.0, 6720.0, 0.0, 0.0]), note="Q_LQR,3: balanced"
        ),
        ControllerSpec(
            "Sigma4",
            np.diag([2525.0, 1400.0, 0.0, 0.0, 80800.0]),
            integrator=True,
            note="Q_check,LQR,4: integrator enhanced",
        ),
    )
    lyap = (
        LyapunovSpec("V1", (0, 1), 0.1, note="common to Sigma1, Sigma2"),
        LyapunovSpec("V2", (1, 2), 0.1, note="common to Sigma2, Sigma3 (P-6)"),
        LyapunovSpec(
            "V3",
            (3, 0),
            0.05,
            integrator=True,
            note="common to Sigma_check4, Sigma_check1",
        ),
    )
    return SwitchedSpec(
        base,
        ctrls,
        lyap,
        leak=leak,
        title="Pendulum experiment III",
        note="Table 7.1, V1/V2/V3 of Sec. 7.1.2 with erratum P-6",
    )


@dataclass(frozen=True, slots=True)
class Exp3Preset:
    """A preset of a switched design and its scenario (``pendulum/exp-3``)."""

    name: str
    title: str
    note: str
    spec: SwitchedSpec
    scenario: Exp3Scenario = field(default_factory=Exp3Scenario)


def _base_spec() -> DesignSpec:
    return DesignSpec(
        plant="pendulum",
        uod={"phi": 0.44, "phi_dot": 2 * np.pi},
        u_max=np.array([12.0]),
        udot_max=np.array([1000.0]),
        tau=np.array([1000.0]),
        alpha=0.0,
        gains="lqr",
        lqr_R=np.array([[10.0]]),
        samples=10_000,
        mc_runs=30,
        mc_t_end=3.0,
    )


EXP3 = Exp3Preset(
    "pendulum/exp-3",
    "Pendulum experiment III: switched RFS, multiple Lyapunov functions",
    "Four LQR controllers (Table 7.1, R = 10), u_max = 12 V, u_dot_max = 1000 V/s, "
    "tau = 1000 1/s; V1 (Sigma1, Sigma2), V2 (Sigma2, Sigma3), V3 (Sigma_check4, "
    "Sigma_check1) each one max-det DA problem with a shared Q; no common P for "
    "all four (a checked Farkas ray). Switched RFS with the inputs and cores "
    "(7.7)/(7.8), the rule base rebuilt from the structure of Table D.1 (a "
    "reconstruction), GINA by Alg. 6.5.1 on the active Lyapunov function, set "
    "points 0.25 m, a ramp to 0.15 m during 12-18 s, -0.3 m at 24 s (rebuilt "
    "from Fig. 7.4).",
    exp3_spec(_base_spec()),
)
"""The ``pendulum/exp-3`` preset: ``synthesize_switched(EXP3.spec)`` then
``run_exp3(design, EXP3.scenario)``."""


# -- the run ------------------------------------------------------------------
_IDX5 = np.array([0, 1, 2, 3, 5])
"""Loop-state indices [phi, x, x_dot, phi_dot, u] that V1, V2 read."""
_POS = 1
_XI = 4


XI_WEIGHT = 1e-9
"""Relative weight of xi in the embedded V1, V2 (which do not read xi)."""


def _embedded(design: SwitchedDesign) -> tuple[Array, Array]:
    """P_k embedded in the loop state (6 x 6), eta_k.

    V1 and V2 do not read xi: their DA is a cylinder along xi. The switching
    laws take positive definite P only (``switching._check_definite``), so xi
    gets the weight ``XI_WEIGHT * lambda_max(P_k)`` (1e-9 relative): with
    lambda_max(P1) ~ 1e5 it matters only for |xi| ~ 100 m s, far beyond the
    run's (|xi| < 0.1 m s, tests/studio/test_exp3.py).
    """
    n = len(design.state_names)
    P = np.zeros((len(design.lyapunov), n, n))
    for k, lv in enumerate(design.lyapunov):
        idx = np.arange(n) if lv.integrator else _IDX5
        P[k][np.ix_(idx, idx)] = lv.P
        if not lv.integrator:
            P[k][_XI, _XI] = XI_WEIGHT * float(np.linalg.eigvalsh(lv.P)[-1])
    return P, np.array([lv.eta for lv in design.lyapunov])


def rfs_inputs(x: Array, x_d: float, xdot_d: float) -> Array:
    """(u1, u2, u3) = (|x_d*'|, |x_d*' - x'|, |x_d* - x|), Sec. 7.1.2."""
    return np.array([abs(xdot_d), abs(xdot_d - x[2]), abs(x_d - x[_POS])])


class _Context:
    """What the plant field, the governor hook and the law share during a run."""

    def __init__(self, n_lyap: int) -> None:
        self.p_t = 0.0
        self.leak = 0.0
        self.k = 0
        self.task = -1
        self.in_da: list[tuple[float, float]] = []
        self.k_log: list[tuple[float, int]] = []
        self.k_switches: list[tuple[float, int, int]] = []
        self.mode = 0
        self.t_switch = -np.inf
        self.mode_prev = 0
        self.n_lyap = n_lyap


class Exp3Law:
    """The hard signal of Exp. III: RFS proposal, Thm 4.3.1 gate (a SwitchingLaw).

    Each sample the rule base's crisp step from the active mode (Def. 5.3.3,
    singleton modes) gives the conclusion weights; the proposal is the largest.
    A proposal that keeps the active Lyapunov function is taken at once (the
    pair has a common P: Prop. 4.2.1 / Cor. 5.2.1); one that changes it is
    taken only when ``MultipleLyapunovSwitching.candidates`` over (V1, V2, V3)
    admits the new function: x in its DA about the temporary set point and
    (4.9). Otherwise the active mode stays (the "*" of Table D.1).
    """

    def __init__(
        self,
        design: SwitchedDesign,
        rules: RuleBase,
        schedule: SetPointSchedule,
        ctx: _Context,
        delta_t: float | None,
        initial: int = 0,
    ) -> None:
        self.rules = rules
        self.schedule = schedule
        self.ctx = ctx
        self.delta_t = delta_t
        self.initial = initial
        P, eta = _embedded(design)
        self.P, self.eta = P, eta
        self.gate = MultipleLyapunovSwitching(P, eta, centre=self._centre)
        self._hot = np.eye(len(MODES))
        self.mode_names = MODES

    def _centre(self, t: float) -> Array:
        c = np.zeros(self.P.shape[1])
        c[_POS] = self.ctx.p_t
        return c

    def reset(self) -> None:
        self.gate.reset()
        c = self.ctx
        c.mode = self.initial
        c.k = LYAPUNOV_OF[self.initial][0]
        c.k_log = [(0.0, c.k)]
        c.k_switches = []
        c.task = -1

    def select(self, t: float, x: Array, active: int) -> int:
        c = self.ctx
        task = self.schedule.task(t)
        if task != c.task:
            self.gate.reset()  # a new set-point task: (4.9) restarts
            V = float(self._V(x, c.k))
            self.gate.activations[c.k] = V
            c.task = task
        if active < 0:
            return c.mode
        x_d, xdot_d = self.schedule.at(t)
        w = self.rules.step(self._hot[active], rfs_inputs(x, x_d, xdot_d))[0]
        w_top = float(np.max(w))
        proposal = active if w[active] >= w_top - 1e-12 else int(np.argmax(w))
        if proposal == active:
            return active
        if c.k in LYAPUNOV_OF[proposal]:
            return self._take(t, active, proposal, c.k)
        allowed = self.gate.candidates(t, x, c.k)
        for k_new in LYAPUNOV_OF[proposal]:
            if k_new in allowed and k_new != c.k:
                self.gate.activations[k_new] = float(self._V(x, k_new))
                c.k_switches.append((t, c.k, k_new))
                c.k_log.append((t, k_new))
                c.k = k_new
                return self._take(t, active, proposal, k_new)
        return active

    def _take(self, t: float, old: int, new: int, k: int) -> int:
        c = self.ctx
        c.mode_prev, c.mode, c.t_switch = old, new, t
        return new

    def _V(self, x: Array, k: int) -> float:
        e = np.asarray(x, dtype=float) - self._centre(0.0)
        return float(e @ self.P[k] @ e)


@dataclass(frozen=True, slots=True)
class Exp3Run:
    """A run of Exp. III: the Trace and the switched-loop evidence.

    ``lyapunov`` (K,) the active Lyapunov function per sample; ``da_ratio``
    (K,) V_k(x - x_t) / eta_k of the active one (<= 1: inside the valid DA);
    ``lyapunov_switches`` (t, from, to); ``P``/``eta`` the functions embedded in
    the loop state.
    """

    trace: Trace
    lyapunov: Array
    da_ratio: Array
    lyapunov_switches: tuple[tuple[float, int, int], ...]
    P: Array
    eta: Array
    x_d: Array
    """(K,) the desired cart position x_d*(t)."""
    lyapunov_names: tuple[str, ...] = ("V1", "V2", "V3")


def _loops(design: SwitchedDesign, ctx: _Context) -> list[ClosedLoop]:
    base = design.spec.base
    model: TSModel = build_model(base, plant=design.plant)
    plant = design.plant.vector_field

    def field(x: Array, u: Array, w: Array | None) -> Array:
        out = plant(x, u)
        out[:, _XI] -= ctx.p_t + ctx.leak * x[:, _XI]
        return out

    loops = []
    for mode in range(len(MODES)):
        loops.append(
            ClosedLoop(
                n=design.plant.n,
                m=model.m,
                gains=np.asarray(design.gains[CONTROLLER_OF[mode]], dtype=float),
                controller_weights=model.weights,
                plant_field=field,
                u_max=np.asarray(base.u_max, dtype=float),
                tau=model.actuator.tau,
                udot_max=np.asarray(base.udot_max, dtype=float),
                controller_blend=model.blend_at,
            )
        )
    return loops


def run_exp3(
    design: SwitchedDesign,
    scenario: Exp3Scenario | None = None,
    progress: object | None = None,
    rules: RuleBase | None = None,
) -> Exp3Run:
    """Simulate Exp. III on the nonlinear pendulum (``simulate_switched``).

    GINA (Alg. 6.5.1) in the set-point hook: with the active V_k, x_t* := x_d*
    when x lies in its DA; otherwise x_t* advances along the line x* = p e_x in
    steps Delta_k = 0.5 sqrt(eta_k / P_k,xx) (each DA then holds its neighbours,
    Assumption 6.5.1, (6.19)) while the next point's DA holds x, at most
    ``iterations`` points per sample; if x has left the DA of x_t*, the
    reference is recomputed by (6.13). The integrator's leak follows the
    applied blend (0 under Sigma_check^4). ``rules``: an edited rule base over
    the same modes and inputs (default :func:`rule_base`).
    """
    sc = scenario or Exp3Scenario()
    leak_of = np.array(
        [
            0.0
            if design.spec.controllers[CONTROLLER_OF[m]].integrator
            else design.spec.leak
            for m in range(len(MODES))
        ]
    )
    ctx = _Context(len(design.lyapunov))
    rules = rule_base() if rules is None else rules
    if tuple(rules.modes) != MODES or len(rules.inputs) != 3:
        raise SpecError(
            f"rules: Exp. III needs the modes {', '.join(MODES)} and three inputs "
            "(u1, u2, u3 of Sec. 7.1.2)"
        )
    law = Exp3Law(design, rules, sc.schedule, ctx, sc.smoothing, sc.initial_mode)
    P, eta = law.P, law.eta
    e_x = np.zeros(P.shape[1])
    e_x[_POS] = 1.0
    step = np.array([0.5 * np.sqrt(eta[k] / P[k][_POS, _POS]) for k in range(len(eta))])
    n = P.shape[1]

    def V(x: Array, p: float, k: int) -> float:
        e = x - p * e_x
        return float(e @ P[k] @ e)

    def hook(t: float, x: Array, mode: int) -> tuple[Array, None]:
        k = ctx.k
        ctx.in_da.append((t, V(x, ctx.p_t, k) / eta[k]))
        x_d, _ = sc.schedule.at(t)
        if V(x, x_d, k) <= eta[k]:
            ctx.p_t = x_d
        else:
            if V(x, ctx.p_t, k) > eta[k]:
                # lost (cannot happen while the DA is invariant): (6.13)
                N = e_x[:, None]
                ctx.p_t = float(
                    reference_equilibrium(P[k] + 1e-12 * np.eye(n), N, x)[_POS]
                )
            for _ in range(sc.iterations):
                gap = x_d - ctx.p_t
                cand = ctx.p_t + float(np.clip(gap, -step[k], step[k]))
                if V(x, cand, k) <= eta[k]:
                    ctx.p_t = cand
                    if cand == x_d:
                        break
                else:
                    break
        # the integrator's leak follows the blend of the ramp (5.4)
        if sc.smoothing is None:
            ctx.leak = float(leak_of[mode])
        else:
            mu = min(max((t - ctx.t_switch) / sc.smoothing, 0.0), 1.0)
            ctx.leak = float((1 - mu) * leak_of[ctx.mode_prev] + mu * leak_of[ctx.mode])
        xt = np.zeros(n)
        xt[_POS] = ctx.p_t
        return xt, None

    loops = _loops(design, ctx)
    x0 = np.zeros(n)
    every = max(1, int(round(sc.sample_time / sc.dt)))
    smoothing = None if sc.smoothing is None else Smoothing(sc.smoothing)
    trace = simulate_switched(
        loops,
        law,
        x0,
        sc.schedule.t_end,
        sc.dt,
        design.state_names,
        smoothing=smoothing,
        x_t=hook,
        progress=progress,  # type: ignore[arg-type]
        every=every,
        method=sc.method,
        record_dt=sc.record_dt,
        mode_names=MODES,
    )
    times = [t for t, _ in ctx.k_log]
    ks = [k for _, k in ctx.k_log]
    lyap = np.array([ks[max(bisect.bisect_right(times, t) - 1, 0)] for t in trace.t])
    XT = trace.x_t
    ratio = np.array(
        [
            float((x - c) @ P[k] @ (x - c)) / eta[k]
            for x, c, k in zip(trace.x, XT, lyap, strict=True)
        ]
    )
    x_d = np.array([sc.schedule.at(float(t))[0] for t in trace.t])
    return Exp3Run(
        trace=trace,
        lyapunov=lyap,
        da_ratio=ratio,
        lyapunov_switches=tuple(ctx.k_switches),
        P=P,
        eta=eta,
        x_d=x_d,
    )


def lyapunov_check(
    run: Exp3Run, schedule: SetPointSchedule = EXP3_SCHEDULE
) -> list[str]:
    """Thm 4.3.1 on the run's Lyapunov functions, per set-point task (check_switches).

    The run is viewed with mode = the active Lyapunov function (V1, V2, V3) and
    its switches; each task is checked on its own (the memory of (4.9)
    restarts with a new set point), with ``every_sample`` (the state in the
    active DA about the temporary set point at every recorded sample).
    """
    tr = run.trace
    out: list[str] = []
    for k, (t0, t1, _, _) in enumerate(schedule.segments):
        sel = (tr.t >= t0) & ((tr.t < t1) | (k == len(schedule.segments) - 1))
        if not np.any(sel):
            continue
        sw = tuple(s for s in run.lyapunov_switches if t0 <= s[0] < t1)
        view = Trace(
            t=tr.t[sel],
            x=tr.x[sel],
            u=tr.u[sel],
            v=tr.v[sel],
            state_names=tr.state_names,
            x_t=tr.x_t[sel],
            mode=run.lyapunov[sel],
            mode_names=run.lyapunov_names,
            switches=sw,
        )
        out += [
            f"task {k + 1}: {m}"
            for m in check_switches(
                view, run.P, run.eta, centre=view.x_t, every_sample=True, rtol=1e-6
            )
        ]
    return out


SWITCH_WINDOW = 0.1
"""Window after a switch in which its jump is sought (s): the preset's delta_t."""


def switch_jump_table(
    run: Exp3Run, window: float = SWITCH_WINDOW
) -> tuple[Array, Array, Array]:
    """Per switch: the jump of v, of u, and whether the switch is counted.

    The jumps are ``tsstudio.setpoint.switching.switch_jumps`` as it is (the
    one definition: max |s(k) - s(k-1)| over the samples t_s <= t_k <= t_s +
    window, all channels), for s = v (the command) and s = u (the plant input,
    the actuator state). Exp. III adds only the selection: a switch is counted
    when the temporary set point x_t* is constant over [t_s - dt, t_s +
    window]. GINA moves x_t* in steps (and the set-point task changes it at
    24 s, together with a switch), and a step of x_t* changes v by F Delta x_t*
    without any switch; such switches are not counted.

    Returns
    -------
    jv, ju : (S,) float
        Per entry of ``run.trace.switches``.
    counted : (S,) bool
    """
    tr = run.trace
    if not (np.isfinite(window) and window >= 0):
        raise SpecError(f"window = {window!r}: must be a finite time >= 0 s")
    jv = _switch_jumps(tr, window=window, signal="v")
    ju = _switch_jumps(tr, window=window, signal="u")
    t = np.asarray(tr.t, dtype=float)
    dt = float(np.min(np.diff(t))) if t.size > 1 else 0.0
    counted = np.zeros(len(tr.switches), dtype=bool)
    for i, (ts, _, _) in enumerate(tr.switches):
        sel = (t >= ts - dt - 1e-12) & (t <= ts + window + 1e-12)
        counted[i] = bool(np.all(tr.x_t[sel] == tr.x_t[sel][:1]))
    return jv, ju, counted


def switch_jumps(
    run: Exp3Run,
    design: SwitchedDesign | None = None,
    window: float = SWITCH_WINDOW,
) -> tuple[float, float]:
    """(largest jump of v, of u) over the counted switches (:func:`switch_jump_table`).

    NaN when no switch is counted. ``design`` is not used (kept for the
    interface of issue 11; the jumps are read from the trace).
    """
    jv, ju, counted = switch_jump_table(run, window)
    if not np.any(counted):
        return float("nan"), float("nan")
    return float(np.max(jv[counted])), float(np.max(ju[counted]))


def mode_sequence(trace: Trace) -> Sequence[str]:
    """The modes in the order they were active (for a note)."""
    out = (
        [MODES[int(trace.mode[0])]]
        if trace.mode is not None and len(trace.mode)
        else []
    )
    out += [MODES[b] for _, _, b in trace.switches]
    return out
