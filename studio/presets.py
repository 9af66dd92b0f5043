"""Presets named after the thesis's experiments, each with what it shows."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from tsstudio.plants.textbook import PDC_GAINS_2_47
from tsstudio.setpoint.scenario import Scenario
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.nested import LevelSpec, NestedSpec
from tsstudio.tracking.plan import (
    BALLBOT_WAYPOINTS_SCENE,
    PENDULUM_TRAJECTORY,
    VTOL_EVASIVE_SCENE,
    TrajectoryScene,
)

__all__ = [
    "PENDULUM_LQR_Q",
    "PENDULUM_UOD",
    "AccScene",
    "BallbotScene",
    "Preset",
    "TrackingScene",
    "TrajectoryScene",
    "get_preset",
    "preset_names",
    "tracking_names",
    "trajectory_names",
]

PENDULUM_UOD = {"phi": 0.44, "phi_dot": 2 * np.pi}
"""UoD (7.3): phi_max = 0.44 rad, phi_dot_max = 2 pi rad/s."""
PENDULUM_LQR_Q = np.diag([51467.0, 71162.0, 0.0, 0.0])
"""Q_LQR of (7.4) (R_LQR = 10)."""


@dataclass(frozen=True, slots=True)
class AccScene:
    """The car-distance scene of Sec. 7.3: no LMI design, a hybrid automaton
    (``kind`` "automaton") or its switched RFS ("rfs"), ``tsstudio.plants.acc``
    (mode flows and rule base reconstructed, docs/decisions.md §10)."""

    kind: str
    x0: tuple[float, float] = (3750.0, 0.0)
    """Start [x (distance, m), v_r (rear car's speed, m/s)]."""
    t_end: float = 1200.0
    plant: str = "acc"
    title: str = ""
    note: str = ""


@dataclass(frozen=True, slots=True)
class BallbotScene:
    """The Ballbot's set-point track of Sec. 7.2.4 (``tsstudio.setpoint.ballbot``):
    two planar units (VCU, PCU) with GINA and the yaw unit, ``variant``
    "linear" (with the transformation unit, 9.75 V) or "ts" (local T-S over the
    yaw, 360 models, 11.3 V); the set points (7.33) activated in sequence."""

    variant: str
    set_points: tuple[Any, ...]
    """``tsstudio.setpoint.ballbot.SetPoint`` items; the first is the start."""
    plant: str = "ballbot"
    title: str = ""
    note: str = ""


@dataclass(frozen=True, slots=True)
class TrackingScene:
    """A trajectory-tracking case of Ch. 12 (LISA-GINA, ``tsstudio.tracking``):
    ``kind`` "pendulum" (Sec. 12.1), "ballbot" (the waypoint trajectory of
    Sec. 12.2 tracked) or "vtol" (Sec. 12.3); ``e0`` the initial error
    e = x_T - x in the scenario's state order (the VTOL's with the actuator)."""

    kind: str
    e0: tuple[float, ...]
    plant: str = ""
    name: str = ""
    title: str = ""
    note: str = ""
    gains: str = "printed"
    """The VTOL's error gains: "printed" (12.21) or "co-design" (per LO sample)."""

    def scenario(self) -> Any:
        """The prepared ``tsstudio.tracking.lisa_gina.TrackingScenario``."""
        from tsstudio.tracking import lisa_gina

        e0 = np.asarray(self.e0, dtype=float)
        if self.kind == "pendulum":
            return lisa_gina.pendulum_scenario(e0_cart=float(e0[1]))
        if self.kind == "ballbot":
            return lisa_gina.ballbot_scenario(e0=e0)
        if self.kind == "vtol":
            return lisa_gina.vtol_scenario(e0=e0, gains=self.gains)
        raise KeyError(f"tracking kind {self.kind!r}")


@dataclass(frozen=True, slots=True)
class Preset:
    name: str
    title: str
    note: str
    spec: Any
    """A DesignSpec (one design), a NestedSpec (Alg. 4.2.1), a SwitchedSpec
    (``tsstudio.synthesis.switched``, experiment III) or an AccScene."""
    scenario: Scenario | None = None
    switched_scenario: Any = None
    """The switched run's scenario (an Exp3Scenario), or None."""

    @property
    def nested(self) -> bool:
        return isinstance(self.spec, NestedSpec)


def _ex223(**kw: object) -> DesignSpec:
    base = {
        "plant": "textbook/ex-2.2.3",
        "uod": {"x1": 1.6},
        "u_max": np.array([7.0]),
        "uod_in_lmi": False,
    }
    base.update(kw)
    return DesignSpec(**base)  # type: ignore[arg-type]


def _pendulum(u_max: float, **kw: object) -> DesignSpec:
    base = {
        "plant": "pendulum",
        "uod": dict(PENDULUM_UOD),
        "u_max": np.array([u_max]),
        "udot_max": np.array([1000.0]),
        "tau": np.array([1000.0]),
        "alpha": 1.4,
        "gains": "lqr",
        "lqr_Q": PENDULUM_LQR_Q,
        "lqr_R": np.array([[10.0]]),
    }
    base.update(kw)
    return DesignSpec(**base)  # type: ignore[arg-type]


_PDC_3_23 = np.concatenate([PDC_GAINS_2_47, np.zeros((2, 1, 1))], axis=2)
_EX322 = {
    "udot_max": np.array([50.0]),
    "tau": np.array([50.0]),
    "gains": _PDC_3_23,
    "alpha": 0.0,
    "uod_in_lmi": True,
}

_ALG_321 = _ex223(
    **_EX322,
    controller_uod={"x1": 1.6},
    uod_search={"x1": (0.8, 1.6)},
    enlarge=True,
    samples=200_000,
)

_TABLE_41 = NestedSpec(
    # q = 3: Table 3.1 / Table 4.1 row 3 at the thesis's UoD x1max = 1.27 (our
    # search of Alg. 3.2.1 part 1 lands at 1.257, eta 1.2; the inner levels then
    # come out smaller: docs/decisions.md §6)
    outer=_ALG_321.replace(uod={"x1": 1.27}, uod_search={}),
    inner=(
        LevelSpec(alpha=1.5, uod={"x1": 1.09}),  # q = 2
        LevelSpec(alpha=3.0, uod={"x1": 0.81}),  # q = 1
    ),
    title="Table 4.1: nested DAs by Algorithm 4.2.1",
    note="zeta = 3 for system (3.22): q = 3 is Table 3.1's design at x1max = 1.27; "
    "q = 2: alpha = 1.5, x1max = 1.09; q = 1: alpha = 3, x1max = 0.81 "
    "(thesis Table 4.1), gains co-designed, Q_q < Q_q+1 (Lemma 4.2.1), each level "
    "enlarged until the nesting condition stops it (thesis: eta = 1.23, det Q = "
    "543.55; eta = 1.38, det Q = 181.26).",
)

_PRESETS = [
    Preset(
        "textbook/ex-2.2.3",
        "Example 2.2.3 P1: PDC design avoiding saturation",
        "MAXDET (2.46) with co-designed PDC gains, alpha = 1.5, u_max = 7; "
        "reproduces the binding gain f2 = [-1.07, -5.06] of (2.47).",
        _ex223(alpha=1.5, gains="co-design", saturation="avoid"),
    ),
    Preset(
        "textbook/ex-2.2.3-p2",
        "Example 2.2.3 P2: fixed PDC gains, no decay rate",
        "The gains (2.47) fixed, alpha = 0: a larger DA than P1 that crosses the "
        "UoD |x1| <= 1.6, so it is not certified for the nonlinear plant (Ch. 3).",
        _ex223(alpha=0.0, gains=PDC_GAINS_2_47, saturation="avoid"),
    ),
    Preset(
        "textbook/ex-2.2.3-p3",
        "Example 2.2.3 P3: over-saturation by polytopic modelling",
        "Lemma 2.2.2 with auxiliary gains (2.48): the largest DA of the example, "
        "with over-saturated states; it crosses the UoD.",
        _ex223(alpha=0.0, gains=PDC_GAINS_2_47, saturation="over"),
    ),
    Preset(
        "textbook/ex-3.2.1",
        "Example 3.2.1: P3 with the UoD as an LMI (3.8)",
        "Adding Q11 <= 1.6^2 (3.5a) keeps the DA inside the UoD (Thm 3.2.1): P5.",
        _ex223(alpha=0.0, gains=PDC_GAINS_2_47, saturation="over", uod_in_lmi=True),
    ),
    Preset(
        "textbook/ex-3.2.2",
        "Example 3.2.2: rate over-saturation",
        "Actuator augmentation (3.22), u_max = 7, u_dot_max = 50, tau = 50, PDC "
        "(3.23); LMIs (3.24) with i = j (Thm 3.2.3): det Q = 580.33 (Table 3.1).",
        _ex223(**_EX322),
    ),
    Preset(
        "textbook/alg-3.2.1",
        "Table 3.1: Algorithm 3.2.1",
        "UoD optimisation (thesis: x1max = 1.27, det Q = 836.50) then level "
        "enlargement on the nonlinear plant (thesis: eta = 1.28, det Q = 1754.30). "
        "The controller keeps the PDC blending of its own 1.6 UoD.",
        _ALG_321,
    ),
    Preset(
        "textbook/table-4.1",
        _TABLE_41.title,
        _TABLE_41.note,
        _TABLE_41,
    ),
    Preset(
        "textbook/ex-9.2.1",
        "Example 9.2.1: SE-NL error dynamics over a trajectory's bounds",
        "Thm 9.2.2: theta1 = x1T^2 + 1 in [1, 2], theta2 = x1T + x2T in [1, 3] "
        "for a reference with x1T in [0, 1], x2T in [1, 2]: r = 4 vertices, "
        "u_e,max = 1. The premises are the reference's (exogenous): the checks "
        "draw premise values inside the bounds (docs/decisions.md §11.e).",
        DesignSpec(
            plant="textbook/ex-9.2.1",
            uod={"x1T": (0.0, 1.0), "x2T": (1.0, 2.0)},
            u_max=np.array([1.0]),
            mc_runs=100,
            samples=20_000,
        ),
    ),
    Preset(
        "pendulum/exp-1",
        "Pendulum experiment I: DA for GINA",
        "16-vertex SE-NL model with the actuator, UoD (7.3), LQR per vertex (7.4), "
        "u_max = 16 V, u_dot_max = 1000 V/s, alpha = 1.4 (Sec. 7.1, Fig. 7.2). "
        "Scenario: set point -0.2 m -> 0.45 m with GINA by Alg. 6.4.1 (7.5); "
        "the thesis reports x_t* = x_d* at t ~ 1.5 s, unstable without GINA.",
        _pendulum(16.0),
        Scenario(
            x0=np.array([0.0, -0.2, 0.0, 0.0, 0.0]),
            x_d=np.array([0.0, 0.45, 0.0, 0.0, 0.0]),
            governor="fuzzy",
        ),
    ),
    Preset(
        "pendulum/exp-2",
        "Pendulum experiment II: limits and full Algorithm 3.2.1",
        "u_max = 33 V, u_dot_max = 1000 V/s, alpha = 1.4, DA enlarged by "
        "Alg. 3.2.1 part 2 (Sec. 7.1, Fig. 7.3). Scenario: from the tilted "
        "x0 = [0.26, 0, 0, 1.1, 0] to x = 0.5 m with GINA by Alg. 6.3.1; x_r* lies "
        "on the side opposite to x_d*.",
        _pendulum(33.0, enlarge=True),
        Scenario(
            x0=np.array([0.26, 0.0, 0.0, 1.1, 0.0]),
            x_d=np.array([0.0, 0.5, 0.0, 0.0, 0.0]),
            governor="optimal",
        ),
    ),
    Preset(
        "textbook/gina-2in",
        "GINA on a two-input spring-mass system (not from the thesis)",
        "A planar mass on springs, x = [p1, p2, v1, v2], two force inputs; its "
        "equilibria form the position plane with u* = K p* != 0, so the level (6.9) "
        "and the binding input of Thm 6.4.2 matter. Linear feedback, DA avoiding "
        "saturation (2.49).",
        DesignSpec(
            plant="ts-vertices",
            uod={},
            u_max=np.array([2.0, 3.0]),
            alpha=0.5,
            vertices_A=np.array(
                [[[0.0, 0, 1, 0], [0, 0, 0, 1], [-1, 0, -0.5, 0], [0, -2, 0, -0.5]]]
            ),
            vertices_B=np.array([[[0.0, 0], [0, 0], [1, 0], [0, 1]]]),
            state_names=("p1", "p2", "v1", "v2"),
            gains="lqr",
            lqr_Q=np.diag([4.0, 4.0, 1.0, 1.0]),
            lqr_R=np.eye(2),
            saturation="avoid",
            x_max={"p1": 3.0, "p2": 3.0},
        ),
        Scenario(
            x0=np.array([-1.0, 0.8, 0.0, 0.0]),
            x_d=np.array([1.5, -1.2, 0.0, 0.0]),
            governor="optimal",
            t_end=20.0,
        ),
    ),
    Preset(
        "pendulum/exp-3-single",
        "Pendulum experiment III: limits (position-oriented controller alone)",
        "u_max = 12 V with Q_LQR,1 of Table 7.1 (Sec. 7.1, Fig. 7.4): the first "
        "controller of experiment III as a single design (pendulum/exp-3 is the "
        "switched experiment).",
        _pendulum(12.0, lqr_Q=np.diag([51470.0, 71160.0, 0.0, 0.0])),
    ),
]


def _exp3() -> Preset:
    # experiment III (tsstudio.setpoint.exp3): imported on first
    # use, it pulls in the switched simulator and synthesis
    from tsstudio.setpoint.exp3 import EXP3

    return Preset(
        EXP3.name, EXP3.title, EXP3.note, EXP3.spec, switched_scenario=EXP3.scenario
    )


_ACC_NOTE = (
    "Sec. 7.3: the rear car follows a leading car at 50 km/h, v_r in [0, 70] "
    "km/h, deceleration below 801 m, acceleration above 3750 m. The mode flows "
    "(a_dec = a_acc = 1 m/s^2) and the rule base of Table 7.2 are "
    "reconstructions (docs/decisions.md §10). "
)


def _acc(kind: str) -> Preset:
    if kind == "automaton":
        title = "Car distance control: the hybrid automaton (Sec. 7.3, Fig. 7.12)"
        note = _ACC_NOTE + "Four modes f1..f4 switched by guards; region stability."
    else:
        title = "Car distance control: the switched RFS (Sec. 7.3, Thm 5.3.1)"
        note = _ACC_NOTE + (
            "The automaton smoothed by recurrent-fuzzy switching (5.5)-(5.10), "
            "checked against the automaton's epsilon-region; tsstudio simulate "
            "prints max |v_r'|, its largest jump and its rms for both scenes."
        )
    return Preset(f"acc/{kind}", title, note, AccScene(kind, title=title, note=note))


_BALLBOT_NOTE = (
    "Sec. 7.2: the velocity unit drives at 0.77 m/s towards the target (7.17) "
    "and brakes inside 0.3 m (Cor. 6.4.2); the position unit takes over when "
    "its V at the reference (6.13) is <= 0.2 (7.19); the yaw unit is a "
    "saturated P-controller (-1 V/rad, 0.7 V, (7.20)); GINA (Alg. 6.3.1) in "
    "both planar units. Set points (7.33): x = -9 m, then yaw pi/2 (while "
    "driving), then yaw -pi/6 on the spot, then x = 0, y = 2.5 m. The position "
    "unit's input matrix (C.5) and the yaw subsystem are reconstructions "
    "(docs/decisions.md §9). "
)


def _ballbot(variant: str) -> Preset:
    from tsstudio.setpoint.ballbot import BALLBOT_EXPERIMENT

    if variant == "linear":
        title = "Ballbot: linear units with the transformation unit (Sec. 7.2.2)"
        note = _BALLBOT_NOTE + (
            "One LQR per unit at yaw 0; the transformation unit (7.23) re-maps "
            "the voltages for the yaw, so the planar limit is 9.75 V (Rmk 7.2.1)."
        )
    else:
        title = "Ballbot: local T-S units over the yaw, 360 models (Sec. 7.2.3)"
        note = _BALLBOT_NOTE + (
            "360 one-degree models with triangular memberships and blended LQR "
            "gains; no transformation unit, the planar limit stays 11.3 V "
            "(Rmk 7.2.2). The 1080 neighbour-pair LMIs are solved on one orbit "
            "of the yaw rotation and all re-checked."
        )
    scene = BallbotScene(variant, BALLBOT_EXPERIMENT, title=title, note=note)
    return Preset(f"ballbot/exp-{variant}", title, note, scene)


def _ballbot_waypoints() -> Preset:
    title = "Ballbot: waypoint trajectory, Algorithm 8.2.1 (Sec. 12.2)"
    note = (
        "Waypoints (12.11) Gamma = [x, y] (gamma_T = 0), constraints (12.12): "
        "|alpha_T|, |beta_T| <= 10 deg, |u_k,T| <= 8 V; VCU damping d_rot = 0.1 "
        "(C.6), the model whose Algorithm 8.2.1 time comes closest to Table 12.1 "
        "(thesis 44.93 s, 43.75 s here) although the text cites (C.4): a "
        "reconstruction (docs/decisions.md §9, §11). Optimise (the CLI's "
        "--optimise): velocities and piece times optimised within (12.13) "
        "(thesis pattern search 43.25 s in 279.92 s)."
    )
    scene = dataclasses.replace(BALLBOT_WAYPOINTS_SCENE, title=title, note=note)
    return Preset("ballbot/waypoints", title, note, scene)


def _vtol_evasive() -> Preset:
    title = "VTOL: evasive manoeuvre, one degree-11 piece (Sec. 12.3)"
    note = (
        "Rest-to-rest [100, 100] -> [200, 100] m through the flat output (12.15), "
        "limits (12.17)/(12.18), timed by BISECT (8.8) from 20 s (thesis t_e = "
        "10 s, max |v1,T| = 14.97). Reconstructions: docs/decisions.md §11.y."
    )
    scene = dataclasses.replace(VTOL_EVASIVE_SCENE, title=title, note=note)
    return Preset("vtol/evasive-trajectory", title, note, scene)


def _pendulum_trajectory() -> Preset:
    title = "Pendulum: cart trajectory through its flat output (Sec. 12.1)"
    note = (
        "Linearised pendulum (12.1), flat output y_f = x - 0.25667 phi (12.2), "
        "rest-to-rest degree-9 pieces 0 -> 1 m -> 0 timed by BISECT (8.8) under "
        "|u_T| <= 0.7 * 12 V = 8.4 V (2.51) and |phi_T| <= 0.44 rad. The thesis's "
        "8 s per piece would need 10.53 V (rho 0.88, not 0.7): its exact trajectory "
        "cannot be recovered (methods-tracking §2.1)."
    )
    scene = dataclasses.replace(PENDULUM_TRAJECTORY, title=title, note=note)
    return Preset("pendulum/trajectory", title, note, scene)


def _tracking(kind: str, small: bool = False) -> Preset:
    if kind == "pendulum":
        name = "pendulum/tracking"
        title = "Pendulum: LISA-GINA removes a 1.2 m error (Sec. 12.1)"
        note = (
            "The linear pendulum (12.1) tracks pendulum/trajectory from a 1.2 m "
            "cart error; rho = 0.7 of 12 V, error LQR Q_LQR,2 / R = 10 (Table 7.1), "
            "DA of that gain avoiding saturation with decay 2 alpha_L, eta0(t) by "
            "(A.16), GINA on the cart error. Allocation \"static (2.50)\" (the CLI's "
            "--allocation static): the 3.6 V share. "
            "alpha_L is computed (thesis-reported 1); docs/decisions.md §11.g."
        )
        e0: tuple[float, ...] = (0.0, 1.2, 0.0, 0.0)
    elif kind == "ballbot":
        name = "ballbot/tracking"
        title = "Ballbot: the waypoint trajectory tracked within 12 V (Sec. 12.2)"
        note = (
            "The planar Ballbot (VCU damping) tracks ballbot/waypoints from 0.5 m "
            "off in x and y; LISA gives the motors 12 V - |u_T| (the trajectory "
            "keeps 8 V), LQR (7.31) with prescribed stability 2 alpha_L, GINA on "
            "the position errors. The thesis plans this trajectory but tracks "
            "nothing on it: the controller is the studio's (§11.g)."
        )
        e0 = (0.5, 0.0, 0.0, 0.0, -0.5, 0.0, 0.0, 0.0)
    else:
        name = "vtol/evasive-small" if small else "vtol/evasive"
        title = (
            "VTOL: a small tracking error on the evasive manoeuvre (Sec. 12.3)"
            if small
            else "VTOL: LISA-GINA from a 50 m / 20 m error (Sec. 12.3)"
        )
        note = (
            "The VTOL (12.14) with its actuator tracks vtol/evasive-trajectory; "
            "the LO error model r = 11 (Thm 9.2.1), the printed gain (12.21) used "
            "as v = v_T + F e_hat (O6), its over-saturating DA, eta0(t) by (A.16) "
            "and (10.15), GINA on the position errors. The printed F reaches a "
            "decay of only about 0.13 on this model (the thesis: 2 alpha_L = 0.66): "
            "the run's notes say which alpha is used; docs/decisions.md §11.g."
        )
        e0 = (
            (-5.0, 0.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
            if small
            else (-50.0, 0.0, -20.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        )
    scene = TrackingScene(kind, e0, plant=kind, name=name, title=title, note=note)
    return Preset(name, title, note, scene)


def _vtol_codesigned() -> Preset:
    name = "vtol/evasive-codesigned"
    title = "VTOL: co-designed error gains meet the LISA condition (Sec. 12.3)"
    note = (
        "As vtol/evasive, but one error gain per LO sample designed with the DA "
        "(over-saturating, decay 2 alpha_L = 1.47, which the printed (12.21) "
        "cannot reach), blended in t: the LISA condition holds and the design is "
        "certified on the LO model; its DA is small, so GINA is slow (c < 1 after "
        "20 s), and without GINA the aircraft rolls over. Not in the thesis."
    )
    e0 = (-50.0, 0.0, -20.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    scene = TrackingScene(
        "vtol", e0, plant="vtol", name=name, title=title, note=note, gains="co-design"
    )
    return Preset(name, title, note, scene)


_TRACKING = {
    "pendulum/tracking": lambda: _tracking("pendulum"),
    "ballbot/tracking": lambda: _tracking("ballbot"),
    "vtol/evasive": lambda: _tracking("vtol"),
    "vtol/evasive-small": lambda: _tracking("vtol", small=True),
    "vtol/evasive-codesigned": _vtol_codesigned,
}
"""Tracking presets (``tsstudio simulate``): LISA-GINA runs of Ch. 12."""

_TRAJECTORIES = {
    "pendulum/trajectory": _pendulum_trajectory,
    "ballbot/waypoints": _ballbot_waypoints,
    "vtol/evasive-trajectory": _vtol_evasive,
}
"""Trajectory presets (``tsstudio trajectory``, the studio's Trajectory panel)."""

_LAZY = {
    **_TRAJECTORIES,
    **_TRACKING,
    "pendulum/exp-3": _exp3,
    "acc/automaton": lambda: _acc("automaton"),
    "acc/rfs": lambda: _acc("rfs"),
    "ballbot/exp-linear": lambda: _ballbot("linear"),
    "ballbot/exp-ts": lambda: _ballbot("ts"),
}
"""Presets built on first use (their modules are heavier or optional)."""

_BY_NAME: dict[str, Preset] = {p.name: p for p in _PRESETS}
_ORDER = [p.name for p in _PRESETS]
_ORDER[
    _ORDER.index("pendulum/exp-3-single") : _ORDER.index("pendulum/exp-3-single")
] = ["pendulum/exp-3"]
_ORDER += ["acc/automaton", "acc/rfs", "ballbot/exp-linear", "ballbot/exp-ts"]
_ORDER += list(_TRAJECTORIES) + list(_TRACKING)


def preset_names() -> list[str]:
    return list(_ORDER)


def tracking_names() -> list[str]:
    """Names of the tracking presets (``TrackingScene``)."""
    return list(_TRACKING)


def trajectory_names() -> list[str]:
    """Names of the trajectory presets (``TrajectoryScene``)."""
    return list(_TRAJECTORIES)


def get_preset(name: str) -> Preset:
    if name not in _BY_NAME and name in _LAZY:
        _BY_NAME[name] = _LAZY[name]()
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(
            f"unknown preset {name!r}; known presets: {', '.join(preset_names())}"
        ) from None
