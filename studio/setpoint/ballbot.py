"""The Ballbot's motion control (Sec. 7.2): velocity, position and yaw units with GINA.

Three units drive the robot between set points (Figs. 7.6 and 7.8):

* the velocity unit (VCU) drives at v_d* towards the target, the direction
  recomputed at every sample (7.17), and brakes to zero velocity inside the
  radius varpi_b (Cor. 6.4.2: x_d* = 0, u_d* = 0);
* the position unit (PCU) takes over once p_V_{x_r*}(x) <= varpi_s <= p_eta0
  (7.19) and stabilises the position set point (7.13);
* the yaw unit (YACU) is the saturated P-controller (7.20) on
  gamma_e = gamma_d* - gamma, the same voltage on every motor; the planar
  units get s_u_max = u_max - gamma_u_max (7.21).

Both planar units carry GINA: the PCU by Alg. 6.3.1 with the reference (6.13)
on N = [e1, e2] (7.14) and the constant level of Cor. 6.4.1 (position
equilibria need u* = 0), ``tsstudio.setpoint.optimal.OptimalGovernor``; the VCU
by Alg. 6.3.1 with (6.13) on N = [e3, e4] (7.18) and the input level (6.9) of
Thm 6.4.2/Cor. 6.4.2 (velocity equilibria need u* != 0), in closed form by
``tsstudio.setpoint.governor.largest_feasible_c``. Its desired set point moves
with the robot (7.17), so the temporary set point of the last sample is the
reference of the next one (it is valid: x stays in its DA).

Two variants (``design_units``):

* ``"linear"`` (Sec. 7.2.2): one LQR per unit at gamma = 0, and the
  transformation unit (7.22)-(7.26) ``tsstudio.plants.ballbot.transformation``
  re-maps the voltages for the actual yaw; the planar limit drops to
  s_u_max = 9.75 V (Rmk 7.2.1; 11.3 / (2 / sqrt 3) = 9.786 V computed);
* ``"ts"`` (Sec. 7.2.3): a local T-S model over the yaw (7.27)/(7.28) with 360
  one-degree models and triangular memberships, T-S controllers blended the
  same way (7.29)/(7.30), s_u_max = 11.3 V (Rmk 7.2.2). Only neighbouring
  models blend, so the DA LMIs need the pairs (i, i), (i, i+1), (i+1, i); the
  family is invariant under a 1-degree rotation, so they are solved on one
  orbit with a rotation-invariant Q (``tsstudio.lmi.symmetry``), and the
  verification re-checks all 1080 pairs.

The DAs come from Alg. 3.2.1 part 1 without a UoD search (the models are
linear) and avoid saturation (Prop. 3.2.1), LQR weights (7.31)/(7.32).

The simulated robot (docs/decisions.md §9): the planar model
``tsstudio.plants.ballbot.planar_matrices`` with the input matrix turned by the
actual yaw, its rotational damping d_rot that of the active unit (the thesis
identifies d_rot per unit, Table C.3), and the authored yaw subsystem; the
loop runs at dt = 10 ms with the plant discretised exactly (zero-order hold).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import control
import numpy as np
import scipy.linalg

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.lmi.symmetry import Symmetry
from tsstudio.model.tsmodel import GridBlending
from tsstudio.plants import ballbot as bb
from tsstudio.setpoint.equilibria import Equilibria
from tsstudio.setpoint.governor import (
    input_level,
    largest_feasible_c,
    reference_equilibrium,
)
from tsstudio.setpoint.optimal import OptimalGovernor
from tsstudio.synthesis.design import Design, DesignSpec
from tsstudio.synthesis.pipeline import synthesize

__all__ = [
    "BALLBOT_EXPERIMENT",
    "UNITS",
    "VARIANTS",
    "BallbotDesign",
    "BallbotSettings",
    "BallbotTrace",
    "SetPoint",
    "design_units",
    "rotated_plant_margin",
    "run_ballbot",
    "unit_spec",
]

UNITS: tuple[str, ...] = ("VCU", "braking", "PCU")
"""The active unit per sample: VCU driving, VCU braking (Cor. 6.4.2), PCU."""
VARIANTS: tuple[str, ...] = ("linear", "ts")

PCU_LQR_Q = np.diag([100.0, 100.0, 100.0, 100.0, 1000.0, 1000.0, 0.0, 0.0])
"""(7.31), with p_R_LQR = diag(4, 4, 4)."""
PCU_LQR_R = 4.0 * np.eye(3)
VCU_LQR_Q = np.diag([5.0, 5.0, 0.2, 0.2, 100.0, 100.0])
"""(7.32), with v_R_LQR = diag(1.2, 1.2, 1.2)."""
VCU_LQR_R = 1.2 * np.eye(3)
TU_GAIN = 2.0 / np.sqrt(3.0)
"""The transformation unit's worst infinity-gain on sum u = 0 over the yaw
(``tsstudio.plants.ballbot.transformation_gain``, Rmk 7.2.1)."""
SETTLING_BAND = 0.02
"""``BallbotTrace.settling_time``: the band, a fraction of the leg's length."""
YAW_MODELS = 360
"""(7.27)-(7.30): r = 359, i = 0..r, one linearisation per degree (B-7)."""


@dataclass(frozen=True, slots=True)
class SetPoint:
    """A desired equilibrium (7.33): position (x, y) [m] and yaw gamma [rad].

    ``after``: None activates it when the previous set point is reached; a
    number activates it that many seconds after the previous activation.
    """

    x: float
    y: float
    gamma: float = 0.0
    after: float | None = None

    def __post_init__(self) -> None:
        for name in ("x", "y", "gamma"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise SpecError(f"set point {name} = {v}: must be a finite number")
        if self.after is not None and not (np.isfinite(self.after) and self.after >= 0):
            raise SpecError(
                f"set point after = {self.after}: seconds >= 0, or None (when reached)"
            )


BALLBOT_EXPERIMENT: tuple[SetPoint, ...] = (
    SetPoint(0.0, 0.0, 0.0),
    SetPoint(-9.0, 0.0, 0.0),
    SetPoint(-9.0, 0.0, np.pi / 2, after=4.0),
    SetPoint(-9.0, 0.0, -np.pi / 6),
    SetPoint(0.0, 2.5, -np.pi / 6),
)
"""The five set points (7.33) (pi/2 and -pi/6 are the yaw, the 5th state, B-6).
The robot starts at the first; the yaw target pi/2 is activated while it drives
to the second (here 4 s after), the others when the previous is reached."""


@dataclass(frozen=True, slots=True)
class BallbotSettings:
    """The architecture's numbers (Sec. 7.2.4)."""

    v_d: float = 0.77
    """VCU speed |v_d*| [m/s] (needs at most 8 V, O1)."""
    brake_radius: float = 0.3
    """varpi_b [m]: braking starts at this distance to the target."""
    switch_value: float = 0.2
    """varpi_s of (7.19): the PCU takes over when p_V_{x_r*} <= varpi_s."""
    yaw_gain: float = -1.0
    """gamma_k of (7.20) [V/rad]."""
    yaw_u_max: float = 0.7
    """gamma_u_max of (7.20) [V]."""
    tol_position: float = 0.05
    """A set point counts as reached within this distance [m] ..."""
    tol_yaw: float = 0.05
    """... this yaw error [rad] ..."""
    tol_speed: float = 0.05
    """... and this speed [m/s], with the PCU's GINA at c = 1."""
    tilt_limit: float = 0.35
    """|alpha| or |beta| beyond this [rad] counts as fallen (the run stops)."""
    plant_d_rot: float | None = None
    """The simulated robot's rotational damping [N m s]: None follows the
    active unit (d_rot,PCU = 0.8 while the PCU acts, d_rot,VCU = 0.1 otherwise,
    as Table C.3 identifies it per unit); a number holds it for the whole run
    (a robustness check, docs/decisions.md §9.1)."""

    def __post_init__(self) -> None:
        for name in ("v_d", "brake_radius", "tol_position", "tol_yaw", "tol_speed"):
            if not getattr(self, name) > 0:
                raise SpecError(f"ballbot.{name} = {getattr(self, name)}: must be > 0")
        if not 0 < self.switch_value <= 1.0:
            raise SpecError(
                f"ballbot.switch_value = {self.switch_value}: (7.19) needs "
                "0 < varpi_s <= p_eta0 = 1"
            )
        if self.plant_d_rot is not None and not 0 <= self.plant_d_rot <= 5.0:
            raise SpecError(
                f"ballbot.plant_d_rot = {self.plant_d_rot}: must be in [0, 5] N m s "
                "or None (the active unit's)"
            )
        if not 0 < self.yaw_u_max < bb.DEFAULT.u_max:
            raise SpecError(
                f"ballbot.yaw_u_max = {self.yaw_u_max}: must be in (0, 12) V"
            )


def planar_limit(variant: str, settings: BallbotSettings | None = None) -> float:
    """s_u_max of the planar units: (7.21); with the TU (Rmk 7.2.1) the thesis's
    9.75 V, or less when a larger yaw limit leaves less: (12 V - gamma_u_max)
    over the TU's worst gain 2/sqrt(3) (9.786 V at 0.7 V)."""
    s = settings or BallbotSettings()
    if variant == "linear":
        return min(9.75, (bb.DEFAULT.u_max - s.yaw_u_max) / TU_GAIN)
    if variant == "ts":
        return bb.DEFAULT.u_max - s.yaw_u_max
    raise SpecError(f"ballbot.variant = {variant!r}: use 'linear' or 'ts'")


def _unit_model(unit: str) -> tuple[Array, Array, Array, Array, tuple[str, ...], tuple]:
    if unit == "pcu":
        A, B = bb.pcu_model()
        return A, B, PCU_LQR_Q, PCU_LQR_R, bb.PCU_STATES, bb.PCU_PAIRS
    if unit == "vcu":
        A, B = bb.vcu_model()
        return A, B, VCU_LQR_Q, VCU_LQR_R, bb.VCU_STATES, bb.VCU_PAIRS
    raise SpecError(f"ballbot unit {unit!r}: use 'pcu' or 'vcu'")


def yaw_cores(count: int = YAW_MODELS) -> Array:
    """The yaw angles of the local models, 0, 1, ..., 359 deg [rad] (7.27)."""
    return np.arange(count) * (2.0 * np.pi / count)


def yaw_blending(count: int = YAW_MODELS) -> GridBlending:
    """Triangular memberships h_i(gamma) over the periodic yaw (7.27)-(7.30)."""
    return GridBlending(premise=0, cores=yaw_cores(count), period=2.0 * np.pi)


def unit_spec(
    unit: str,
    variant: str,
    settings: BallbotSettings | None = None,
    models: int = YAW_MODELS,
    mc_runs: int = 200,
    samples: int = 20_000,
) -> DesignSpec:
    """The DA design of one unit: LQR (7.31)/(7.32), saturation avoided (Prop. 3.2.1).

    ``"linear"``: the gamma = 0 model; ``"ts"``: ``models`` models over the yaw
    (A, R(gamma_i) B) with F_i = F_0 R(gamma_i)^T, which is the LQR of model i
    (LQR is rotation-equivariant: the weights are invariant), vertex groups of
    neighbours and the 1-model rotation as the family's symmetry.
    """
    A, B, Qw, Rw, names, pairs = _unit_model(unit)
    K, _, _ = control.lqr(A, B, Qw, Rw)
    F0 = -np.asarray(K)
    u_max = np.full(3, planar_limit(variant, settings))
    common = dict(
        plant="ts-vertices",
        uod={},
        u_max=u_max,
        saturation="avoid",
        state_names=names,
        mc_runs=mc_runs,
        samples=samples,
        lqr_Q=Qw,
        lqr_R=Rw,
    )
    n = A.shape[0]
    if variant == "linear":
        return DesignSpec(
            vertices_A=A[None],
            vertices_B=B[None],
            gains=F0[None],
            title=f"Ballbot {unit.upper()}, linear with the transformation unit "
            "(Sec. 7.2.2)",
            note="LQR (7.31)/(7.32); s_u_max = 9.75 V (Rmk 7.2.1).",
            **common,
        )
    R = bb.rotation(yaw_cores(models), pairs, n)
    return DesignSpec(
        vertices_A=np.repeat(A[None], models, axis=0),
        vertices_B=R @ B,
        gains=F0 @ np.transpose(R, (0, 2, 1)),
        vertex_groups=tuple((i, (i + 1) % models) for i in range(models)),
        symmetry=Symmetry(
            G=bb.rotation(2.0 * np.pi / models, pairs, n),
            perm=tuple((i + 1) % models for i in range(models)),
            label=f"rotation by {360 / models:g} deg about the vertical",
        ),
        title=f"Ballbot {unit.upper()}, local T-S over the yaw, {models} models "
        "(Sec. 7.2.3)",
        note="LQR (7.31)/(7.32) per model; s_u_max = 11.3 V (Rmk 7.2.2).",
        **common,
    )


@dataclass(frozen=True, slots=True)
class BallbotDesign:
    """The two planar units of one variant, each a verified Design."""

    variant: str
    pcu: Design
    vcu: Design
    settings: BallbotSettings
    seconds: dict[str, float] = field(default_factory=dict)
    """Wall time of each unit's synthesis (solve and verification) [s]."""

    @property
    def u_max(self) -> float:
        """s_u_max of the planar units [V]."""
        return float(self.pcu.spec.u_max[0])


@lru_cache(maxsize=8)
def _cached(
    variant: str, settings: BallbotSettings, models: int, mc_runs: int, samples: int
) -> BallbotDesign:
    import time

    out: dict[str, Design] = {}
    secs: dict[str, float] = {}
    for unit in ("pcu", "vcu"):
        t0 = time.perf_counter()
        spec = unit_spec(unit, variant, settings, models, mc_runs, samples)
        out[unit] = synthesize(spec)
        secs[unit] = time.perf_counter() - t0
    return BallbotDesign(variant, out["pcu"], out["vcu"], settings, secs)


def design_units(
    variant: str,
    settings: BallbotSettings | None = None,
    models: int = YAW_MODELS,
    mc_runs: int = 200,
    samples: int = 20_000,
) -> BallbotDesign:
    """Synthesise and verify the PCU and VCU of a variant (cached per process).

    ``models``: the T-S variant's yaw models (360 in the thesis; fewer for a
    quick look); ``mc_runs``, ``samples``: each unit's verification effort.
    """
    if variant not in VARIANTS:
        raise SpecError(f"ballbot.variant = {variant!r}: use 'linear' or 'ts'")
    if not 3 <= int(models) <= 3600:
        raise SpecError(f"ballbot.models = {models}: must be in [3, 3600]")
    return _cached(
        variant, settings or BallbotSettings(), int(models), int(mc_runs), int(samples)
    )


def rotated_plant_margin(design: Design, unit: str, samples: int = 401) -> float:
    """The Lyapunov margin of the T-S unit on the ROTATED plant (A, R(gamma) B).

    The certificate covers the LO model (7.27)/(7.28), whose blend of two
    neighbours is a chord of the arc R(gamma) B. Here the blended controller
    (7.29)/(7.30) acts on the rotated model itself: the smallest spare decay
    rate -lambda_max(Q^-1/2 (X Q + Q X^T) Q^-1/2) [1/s] over ``samples`` yaws in
    [0, 2] models' spacing. P is invariant under the 1-model rotation (and A
    commutes with every rotation), so these yaws stand for all; a sample
    check, not a proof between the samples. The input boxes need no check:
    the blend of the F_i keeps them (convexity).
    """
    A, B, *_ = _unit_model(unit)
    pairs = bb.PCU_PAIRS if unit == "pcu" else bb.VCU_PAIRS
    F = np.asarray(design.gains)
    r, n = F.shape[0], A.shape[0]
    Q = design.level.eta0 * np.linalg.inv(design.P)
    w, U = np.linalg.eigh(Q)
    Si, S = (U / np.sqrt(w)) @ U.T, (U * np.sqrt(w)) @ U.T
    g = np.linspace(0.0, 2.0 * (2.0 * np.pi / r), samples)
    h = yaw_blending(r).weights(g[:, None])  # (K, r), two non-zero per row
    Fb = np.einsum("kr,rmn->kmn", h, F)
    X = A[None] + bb.rotation(g, pairs, n) @ B[None] @ Fb
    Xs = Si[None] @ X @ S[None]
    M = Xs + np.transpose(Xs, (0, 2, 1))
    return float(-np.max(np.linalg.eigvalsh(M)[:, -1]))


# -- the run ---------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class BallbotTrace:
    """A simulated Ballbot run (Sec. 7.2.4); arrays per sample, SI units."""

    t: Array
    x: Array
    """(N, 11) states in the order of ``tsstudio.plants.ballbot.STATE_NAMES``."""
    u: Array
    """(N, 3) motor voltages [V] (after the transformation unit and the yaw unit),
    clipped at the motors' +-12 V."""
    u_demand: Array
    """(N, 3) the voltages the units ask for before that clip (over-saturation
    shows here: |u_demand| > 12 V)."""
    unit: Array
    """(N,) int, index into ``UNITS``."""
    target: Array
    """(N,) int, the active set point."""
    x_t: Array
    """(N, 11) GINA's temporary set point (position entries in the PCU, velocity
    entries in the VCU; the yaw entry is gamma_d*)."""
    c: Array
    V: Array
    """(N,) V of the active unit at its temporary set point ..."""
    eta: Array
    """(N,) ... and the level of that DA: V <= eta is inside."""
    activated: Array
    reached: Array
    """(k,) activation and reaching time of each set point [s] (nan: never)."""
    superseded: Array
    """(k,) bool: the next set point was activated before this one was reached
    (x_d,2* of (7.33): the yaw target pi/2 comes while the robot drives)."""
    events: tuple[tuple[float, str], ...]
    fell: bool
    set_points: tuple[SetPoint, ...]
    variant: str
    gina: bool
    u_max: float
    """s_u_max of the planar units [V]."""

    @property
    def in_da(self) -> Array:
        """(N,) bool: the state lies in the DA of the active unit's set point."""
        return self.eta * (1.0 + 1e-9) + 1e-12 >= self.V

    def leg_time(self, k: int) -> float:
        """Time from the activation of set point k to its reaching [s] (nan)."""
        return float(self.reached[k] - self.activated[k])

    def settling_time(
        self, k: int, band: float = SETTLING_BAND, min_length: float = 0.3
    ) -> float:
        """The position's settling time on the leg to set point k [s]: from its
        activation to the first sample after which the planar distance to it
        stays within ``band`` of the leg's length (the distance at the
        activation), the textbook 2 % settling time of a step. The thesis reads
        its leg times off Figs. 7.10/7.11 (Sec. 7.2.4) and names no band; the
        stricter ``leg_time`` (the settings' tolerances, by default 5 cm, 0.05
        rad and 0.05 m/s, with the PCU's c = 1) is what activates the next set
        point. nan for a leg shorter than
        ``min_length`` [m] at its activation (a yaw-only set point; 0.3 m is
        varpi_b, below which the VCU does not drive), one never activated, or
        one whose window (to the next activation or the run's end) ends
        outside the band.
        """
        if not 0 < band < 1:
            raise SpecError(f"settling band = {band}: must be in (0, 1)")
        n = len(self.set_points)
        if not 0 < k < n:
            raise SpecError(
                f"settling_time: set point index {k} must be in [1, {n - 1}]"
            )
        sp, a = self.set_points[k], float(self.activated[k])
        end = float(self.activated[k + 1]) if k + 1 < n else np.inf
        end = end if np.isfinite(end) else np.inf
        idx = np.flatnonzero((self.t >= a - 1e-9) & (self.t < end - 1e-9))
        if not np.isfinite(a) or len(idx) == 0:
            return float("nan")
        dist = np.hypot(sp.x - self.x[idx, 0], sp.y - self.x[idx, 1])
        if dist[0] < min_length:
            return float("nan")
        outside = np.flatnonzero(dist > band * dist[0])
        if len(outside) == 0:
            return 0.0
        if outside[-1] + 1 >= len(idx):
            return float("nan")
        return float(self.t[idx[outside[-1] + 1]] - a)


def _zoh(A: Array, B: Array, dt: float) -> tuple[Array, Array]:
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A * dt, B * dt
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2.0 * np.pi) - np.pi)


class _Plant:
    """The simulated robot, exactly discretised per rotational damping."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.steps: dict[float, tuple[Array, Array, Array, Array]] = {}

    def step(self, x: Array, u: Array, d_rot: float) -> Array:
        if d_rot not in self.steps:
            A, B = bb.planar_matrices(d_rot)
            A3, b3 = bb.yaw_matrices(d_rot)
            dt = self.dt
            self.steps[d_rot] = (*_zoh(A, B, dt), *_zoh(A3, b3[:, None], dt))
        Pp, Gp, Py, Gy = self.steps[d_rot]
        out = x.copy()
        R = bb.rotation(x[4], bb.PCU_PAIRS, 8)
        out[bb.PCU_INDEX] = Pp @ x[bb.PCU_INDEX] + R @ (Gp @ u)
        out[bb.YAW_INDEX] = Py @ x[bb.YAW_INDEX] + Gy[:, 0] * float(np.sum(u))
        return out


class _Unit:
    """One planar unit's controller: gains at the yaw, P, level."""

    def __init__(self, design: Design, variant: str) -> None:
        self.P = design.P
        self.eta0 = float(design.level.eta0)
        self.F = design.gains  # (r, m, n)
        self.blending = yaw_blending(self.F.shape[0]) if variant == "ts" else None

    def gain(self, gamma: float) -> Array:
        """sum_i h_i(gamma) F_i (7.29)/(7.30), or the one F."""
        if self.blending is None:
            return self.F[0]
        h = self.blending.weights(np.array([[gamma]]))[0]
        k = np.flatnonzero(h)
        return np.tensordot(h[k], self.F[k], axes=1)


def run_ballbot(
    design: BallbotDesign,
    set_points: tuple[SetPoint, ...] | list[SetPoint] = BALLBOT_EXPERIMENT,
    *,
    x0: Array | None = None,
    gina: bool = True,
    t_end: float | None = None,
    dt: float = 0.01,
) -> BallbotTrace:
    """Simulate the architecture of Sec. 7.2 through the set points (7.33).

    ``gina=False`` applies each unit's desired set point directly (x_t* =
    x_d*), the comparison of Sec. 7.2.4 ("unstable without GINA"). The run
    stops after the last set point is reached (plus 2 s), when the robot
    falls (|tilt| > ``settings.tilt_limit``) or at ``t_end`` (default 40 s
    per set point).
    """
    sps = tuple(set_points)
    if len(sps) < 2:
        raise SpecError("ballbot.set_points: need a start and at least one target")
    if not (np.isfinite(dt) and 1e-4 <= dt <= 0.05):
        raise SpecError(f"ballbot.dt = {dt}: must be in [1e-4, 0.05] s")
    s = design.settings
    t_end = 40.0 * (len(sps) - 1) if t_end is None else float(t_end)
    plant = _Plant(dt)
    pcu = _Unit(design.pcu, design.variant)
    vcu = _Unit(design.vcu, design.variant)
    u_lim = design.u_max
    Np = np.zeros((8, 2))
    Np[0, 0] = Np[1, 1] = 1.0  # (7.14)
    eq_p = Equilibria(Np, np.zeros((3, 2)), 8)
    Nv, Uv = bb.vcu_equilibria()  # (7.18), exact with the printed numbers
    x = np.zeros(11) if x0 is None else np.asarray(x0, dtype=float).copy()
    if x.shape != (11,) or not np.all(np.isfinite(x)):
        raise SpecError("ballbot.x0: need 11 finite states (7.11)")
    if x0 is None:
        x[0], x[1], x[4] = sps[0].x, sps[0].y, sps[0].gamma

    k_sp = 0
    activated = np.full(len(sps), np.nan)
    reached = np.full(len(sps), np.nan)
    activated[0] = 0.0
    events: list[tuple[float, str]] = []
    unit = 2
    gov: OptimalGovernor | None = None
    v_t: Array | None = None  # the VCU's temporary set point (velocity coords)

    def pcu_governor(sp: SetPoint) -> OptimalGovernor:
        xd = np.zeros(8)
        xd[0], xd[1] = sp.x, sp.y
        g = OptimalGovernor(P=pcu.P, eta0=pcu.eta0, equilibria=eq_p, x_d=xd)
        return g

    def u_star(v: Array, gamma: float) -> Array:
        """u* of a velocity equilibrium at the yaw (ts: the model turns)."""
        if design.variant == "ts":
            v = bb.rotation(-gamma, ((0, 1),), 2) @ v  # u*(gamma) = U R(-gamma) v
        return Uv @ v

    def v_point(v: Array) -> Array:
        """The velocity equilibrium x* = N v (T-S: N turned with the yaw)."""
        return Nv @ v  # N commutes with the yaw rotation (tilt block a J)

    def reference_velocity(xv: Array) -> Array:
        """v of the VCU's reference (6.13) on N (7.18) for the state xv."""
        return np.linalg.lstsq(Nv, reference_equilibrium(vcu.P, Nv, xv), rcond=None)[0]

    def largest_c(
        v_r: Array, xv: Array, xd_v: Array, ud_v: Array, gamma: float
    ) -> float | None:
        """Alg. 6.3.1 lines 7-8 in closed form on the segment from x_r* = N v_r."""
        xr_v, ur_v = v_point(v_r), u_star(v_r, gamma)
        return largest_feasible_c(
            xv - xr_v,
            xd_v - xr_v,
            vcu.P,
            ur_v,
            ud_v - ur_v,
            np.full(3, u_lim),
            vcu.eta0,
        )

    gov = pcu_governor(sps[0])
    nsteps = int(round(t_end / dt)) + 1
    T = np.zeros(nsteps)
    X = np.zeros((nsteps, 11))
    U = np.zeros((nsteps, 3))
    UD = np.zeros((nsteps, 3))
    UNIT = np.zeros(nsteps, dtype=int)
    TGT = np.zeros(nsteps, dtype=int)
    XT = np.zeros((nsteps, 11))
    C = np.zeros(nsteps)
    VV = np.zeros(nsteps)
    ETA = np.zeros(nsteps)
    fell = False
    done_at: float | None = None
    k = 0
    for k in range(nsteps):
        t = k * dt
        sp = sps[k_sp]
        # -- activation of the next set point (7.33) --------------------------
        if k_sp + 1 < len(sps):
            nxt = sps[k_sp + 1]
            ready = (
                not np.isnan(reached[k_sp])
                if nxt.after is None
                else t >= activated[k_sp] + nxt.after - 1e-9
            )
            if ready:
                k_sp += 1
                sp = nxt
                activated[k_sp] = t
                events.append((t, f"set point {k_sp + 1} activated"))
                dist = float(np.hypot(sp.x - x[0], sp.y - x[1]))
                if dist > s.brake_radius:
                    if unit == 2:
                        events.append((t, "VCU active"))
                    v_t = None if unit == 2 else v_t  # the VCU keeps its set point
                    unit = 0
                elif unit == 2:  # near, at rest in the PCU: a new PCU governor
                    gov = pcu_governor(sp)
                else:  # near while the VCU drives: brake, (7.19) hands over
                    if unit == 0:
                        events.append((t, "braking (Cor. 6.4.2)"))
                    unit = 1
        gamma = float(x[4])
        xp, xv = x[bb.PCU_INDEX], x[bb.VCU_INDEX]
        dp = np.array([sp.x - x[0], sp.y - x[1]])
        dist = float(np.hypot(*dp))
        x_t_full = np.zeros(11)
        # -- VCU: drive (7.17) or brake (Cor. 6.4.2); switch by (7.19) --------
        if unit in (0, 1):
            if unit == 0 and dist <= s.brake_radius:
                unit = 1
                events.append((t, "braking (Cor. 6.4.2)"))
            if unit == 1:
                xr_p = reference_equilibrium(pcu.P, Np, xp)
                e = xp - xr_p
                if float(e @ pcu.P @ e) <= s.switch_value:
                    unit = 2
                    gov = pcu_governor(sp)
                    events.append((t, "PCU active (7.19)"))
        if unit in (0, 1):
            v_d = np.zeros(2) if unit == 1 or dist == 0 else s.v_d * dp / dist
            xd_v, ud_v = v_point(v_d), u_star(v_d, gamma)
            if not gina:
                xt_v, ut_v, c = xd_v, ud_v, 1.0
            else:
                if v_t is None:
                    v_t = reference_velocity(xv)
                c_new = largest_c(v_t, xv, xd_v, ud_v, gamma)
                if c_new is None:  # x left the DA of the last set point: (6.13) again
                    v_t = reference_velocity(xv)
                    c_new = largest_c(v_t, xv, xd_v, ud_v, gamma) or 0.0
                c = float(c_new)
                v_t = v_t + c * (v_d - v_t)
                xt_v, ut_v = v_point(v_t), u_star(v_t, gamma)
            F = vcu.gain(gamma)
            u_s = ut_v + F @ (xv - xt_v)
            e = xv - xt_v
            V = float(e @ vcu.P @ e)
            eta = float(input_level(ut_v, np.full(3, u_lim), vcu.eta0))
            x_t_full[bb.VCU_INDEX] = xt_v
            x_t_full[0:2] = (sp.x, sp.y)
        # -- PCU: Alg. 6.3.1 with Cor. 6.4.1 ------------------------------------
        else:
            if not gina:
                xt_p = np.zeros(8)
                xt_p[0], xt_p[1] = sp.x, sp.y
                c = 1.0
            else:
                st = gov.step(xp)
                xt_p, c = st.x_t, float(st.c)
            F = pcu.gain(gamma)
            u_s = F @ (xp - xt_p)
            e = xp - xt_p
            V = float(e @ pcu.P @ e)
            eta = pcu.eta0
            x_t_full[bb.PCU_INDEX] = xt_p
        # -- YACU (7.20) and the transformation unit (7.22) --------------------
        g_e = _wrap(sp.gamma - gamma)
        u_yaw = float(np.clip(s.yaw_gain * g_e, -s.yaw_u_max, s.yaw_u_max))
        x_t_full[4] = sp.gamma
        if design.variant == "linear":
            u_s = bb.transformation(gamma) @ u_s
        u_dem = u_s + u_yaw
        u = np.clip(u_dem, -bb.DEFAULT.u_max, bb.DEFAULT.u_max)
        T[k], X[k], U[k], UNIT[k], TGT[k] = t, x, u, unit, k_sp
        UD[k] = u_dem
        XT[k], C[k], VV[k], ETA[k] = x_t_full, c, V, eta
        # -- reached? ---------------------------------------------------------------
        if (
            np.isnan(reached[k_sp])
            and unit == 2
            and c >= 1.0
            and dist <= s.tol_position
            and abs(g_e) <= s.tol_yaw
            and float(np.hypot(x[5], x[6])) <= s.tol_speed
        ):
            reached[k_sp] = t
            events.append((t, f"set point {k_sp + 1} reached"))
            if k_sp == len(sps) - 1:
                done_at = t
        if done_at is not None and t >= done_at + 2.0:
            break
        if max(abs(x[2]), abs(x[3])) > s.tilt_limit or not np.all(np.isfinite(x)):
            fell = True
            events.append((t, "fallen: |tilt| beyond the limit"))
            break
        if s.plant_d_rot is not None:
            d_rot = s.plant_d_rot
        else:
            d_rot = bb.DEFAULT.d_rot_pcu if unit == 2 else bb.DEFAULT.d_rot_vcu
        x = plant.step(x, u, d_rot)
    n = k + 1
    return BallbotTrace(
        t=T[:n],
        x=X[:n],
        u=U[:n],
        u_demand=UD[:n],
        unit=UNIT[:n],
        target=TGT[:n],
        x_t=XT[:n],
        c=C[:n],
        V=VV[:n],
        eta=ETA[:n],
        activated=activated,
        reached=reached,
        superseded=np.array(
            [
                np.isnan(reached[k])
                and k + 1 < len(sps)
                and np.isfinite(activated[k + 1])
                for k in range(len(sps))
            ]
        ),
        events=tuple(events),
        fell=fell,
        set_points=sps,
        variant=design.variant,
        gina=gina,
        u_max=u_lim,
    )
