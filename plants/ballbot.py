"""Ballbot (Sec. 6.4 Ex. 6.4.1, Sec. 7.2, App. C.2): a robot balancing on a ball.

State order (7.11), SI units and radians::

    x = [x, y, alpha, beta, gamma, x_dot, y_dot, psi_dot, alpha_dot, beta_dot,
         gamma_dot]

(x, y) is the ball's centre, alpha and beta the body's tilts about the x and y
axes, gamma its yaw (gamma = 0: omniwheel 1 points in +x), psi the ball's spin
about the vertical. Inputs: the three motor voltages u1..u3 [V], |u_i| <= 12 V.

What the thesis gives and what is rebuilt here (docs/decisions.md §9):

* the position unit's model (C.4) ``PCU_A`` as printed (row 4 read as
  [0 0 0 0 0 0 0 1], B-8) and the velocity unit's (C.6)/(C.7) ``VCU_A``,
  ``VCU_B`` as printed;
* (C.5), the position unit's input matrix, is missing from the text. It is
  rebuilt as ``pB = [0_4x3; rows 3..6 of vB]`` (B-9): B does not depend on
  d_rot, which enters only the damping columns of A; every damping entry of
  pA over vA is (k2 + d_rot,PCU)/(k2 + d_rot,VCU) = 1.66301 (O2);
* the common mode: 10.5299 != 2 * 5.2649 (rounding) makes u = [1, 1, 1] act
  on the planar motion with a singular value ~1e-4, a print artefact. The
  planar input matrices' wheel columns are made exact 120-degree rotations of
  one column (``planar_input``), so they sum to zero and a common-mode
  voltage only yaws the robot;
* the planar model at a yaw angle gamma is the gamma = 0 model with the input
  matrix rotated, B(gamma) = R(gamma) B (``rotation``): A commutes with the
  rotation of every planar pair of states ((x, y), (alpha, beta), ...), which
  the printed matrices satisfy exactly, and wheel k's column is wheel 1's
  rotated by (k - 1) 120 deg;
* the yaw subsystem x3 = [gamma, psi_dot, gamma_dot] (12.7) is not printed. It
  is authored from the motor model (C.3) and Tables C.2/C.3 with one assumed
  dimension, the omniwheel radius ``r_W`` (``yaw_matrices``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tsstudio.arrays import Array

__all__ = [
    "INPUT_NAMES",
    "PCU_A",
    "PCU_INDEX",
    "PCU_PAIRS",
    "PCU_STATES",
    "STATE_NAMES",
    "STATE_UNITS",
    "T2",
    "VCU_A",
    "VCU_B",
    "VCU_INDEX",
    "VCU_PAIRS",
    "VCU_STATES",
    "YAW_INDEX",
    "BallbotParams",
    "damping_ratio",
    "max_stationary_speed",
    "pcu_model",
    "planar_input",
    "planar_matrices",
    "rotation",
    "stationary_input",
    "tilt_ratio",
    "transformation",
    "transformation_gain",
    "vcu_equilibria",
    "vcu_model",
    "vector_field",
    "wheel_angles",
    "yaw_matrices",
]

STATE_NAMES: tuple[str, ...] = (
    "x",
    "y",
    "alpha",
    "beta",
    "gamma",
    "x_dot",
    "y_dot",
    "psi_dot",
    "alpha_dot",
    "beta_dot",
    "gamma_dot",
)
"""The state vector (7.11)."""
STATE_UNITS: tuple[str, ...] = (
    "m",
    "m",
    "rad",
    "rad",
    "rad",
    "m/s",
    "m/s",
    "rad/s",
    "rad/s",
    "rad/s",
    "rad/s",
)
INPUT_NAMES: tuple[str, ...] = ("u1", "u2", "u3")

PCU_STATES: tuple[str, ...] = (
    "x",
    "y",
    "alpha",
    "beta",
    "x_dot",
    "y_dot",
    "alpha_dot",
    "beta_dot",
)
"""The position unit's states (7.12)."""
VCU_STATES: tuple[str, ...] = (
    "alpha",
    "beta",
    "x_dot",
    "y_dot",
    "alpha_dot",
    "beta_dot",
)
"""The velocity unit's states (7.15)."""
PCU_INDEX = np.array([STATE_NAMES.index(s) for s in PCU_STATES])
VCU_INDEX = np.array([STATE_NAMES.index(s) for s in VCU_STATES])
YAW_INDEX = np.array([STATE_NAMES.index(s) for s in ("gamma", "psi_dot", "gamma_dot")])
PCU_PAIRS: tuple[tuple[int, int], ...] = ((0, 1), (2, 3), (4, 5), (6, 7))
"""Planar pairs of the PCU state that a yaw rotation turns together."""
VCU_PAIRS: tuple[tuple[int, int], ...] = ((0, 1), (2, 3), (4, 5))

PCU_A = np.array(
    [
        [0, 0, 0, 0, 1, 0, 0, 0],
        [0, 0, 0, 0, 0, 1, 0, 0],
        [0, 0, 0, 0, 0, 0, 1, 0],
        [0, 0, 0, 0, 0, 0, 0, 1],
        [0, 0, 0, -7.5217, -82.0290, 0, 0, 17.8823],
        [0, 0, 7.5217, 0, 0, -82.0290, -17.8823, 0],
        [0, 0, 38.4979, 0, 0, -271.7613, -59.2440, 0],
        [0, 0, 0, 38.4979, 271.7613, 0, 0, -59.2440],
    ],
    dtype=float,
)
"""(C.4), position unit, d_rot = 0.8 N m s; row 4 read as [0 0 0 0 0 0 0 1] (B-8)."""
VCU_A = np.array(
    [
        [0, 0, 0, 0, 1, 0],
        [0, 0, 0, 0, 0, 1],
        [0, -7.5217, -49.3257, 0, 0, 10.7530],
        [7.5217, 0, 0, -49.3257, -10.7530, 0],
        [38.4979, 0, 0, -163.4155, -35.6246, 0],
        [0, 38.4979, 163.4155, 0, 0, -35.6246],
    ],
    dtype=float,
)
"""(C.6), velocity unit, d_rot = 0.1 N m s."""
VCU_B = np.array(
    [
        [0, 0, 0],
        [0, 0, 0],
        [0, -2.7525, 2.7525],
        [3.1784, -1.5892, -1.5892],
        [10.5299, -5.2649, -5.2649],
        [0, 9.1192, -9.1192],
    ],
    dtype=float,
)
"""(C.7)."""

T2 = np.array([[0.0, 1.0, -1.0], [2.0, -1.0, -1.0], [1.0, 1.0, 1.0]])
"""The input map u~ = T2 u of the decoupled subsystems (12.8)-(12.9): u~1 drives
x, u~2 drives y, u~3 = sum u yaws."""


@dataclass(frozen=True, slots=True)
class BallbotParams:
    """Tables C.2 (bodies) and C.3 (motors, gears), App. C.2; SI units."""

    m_F: float = 7.839
    """Extended frame mass (frame, motors, clips, omniwheels) [kg]."""
    Theta_F_xy: float = 0.335
    """Extended frame moment of inertia about x and y [kg m^2]."""
    Theta_F_z: float = 0.085
    """Extended frame moment of inertia about z [kg m^2]."""
    l: float = 0.300
    """Height of the extended frame's centre above the ball centre [m]."""
    m_B: float = 2.319
    """Ball mass [kg]."""
    Theta_B: float = 0.024
    """Ball moment of inertia [kg m^2]."""
    r_B: float = 0.125
    """Ball radius [m]."""
    d_spin: float = 0.170
    """Ball spin friction d [N m s]."""
    eta_w: float = np.pi / 4
    """Omniwheel work angle eta [rad] (printed as omega)."""
    k_M: float = 19.1e-3
    """Torque constant [N m/A]."""
    k_E_rpm: float = 2.0e-3
    """Voltage constant [V/rpm] (printed "2.0 MV/rpm", read as mV/rpm, B-10)."""
    eta_M: float = 0.83
    """Motor efficiency."""
    R_M: float = 0.41
    """Terminal resistance [Ohm]."""
    u_max: float = 12.0
    """Motor voltage limit [V] (amplitude range [0, 12] V)."""
    i_G: float = 43.0
    """Gear ratio."""
    eta_G: float = 0.70
    """Gear efficiency."""
    d_rot_pcu: float = 0.8
    """Rotational damping of the position unit's model [N m s]."""
    d_rot_vcu: float = 0.1
    """Rotational damping of the velocity unit's model [N m s]."""
    r_W: float = 0.05
    """Omniwheel radius [m]: NOT in the thesis, assumed for the authored yaw
    subsystem (``yaw_matrices``) and the mesh."""
    frame_height: float = 0.60
    """Height of the aluminium frame [m] (Sec. 7.2.1)."""

    @property
    def k_E(self) -> float:
        """Voltage constant [V s/rad]: k_E_rpm * 60 / (2 pi) = 0.019099."""
        return self.k_E_rpm * 60.0 / (2.0 * np.pi)

    @property
    def k1(self) -> float:
        """Torque per volt k_M i_G eta_M eta_G / R_M [N m/V], (C.2): 1.16384."""
        return self.k_M * self.i_G * self.eta_M * self.eta_G / self.R_M

    @property
    def k2(self) -> float:
        """Back-EMF damping k_E k_M i_G^2 eta_M eta_G / R_M [N m s], (C.2): 0.955793."""
        return self.k_E * self.k_M * self.i_G**2 * self.eta_M * self.eta_G / self.R_M


DEFAULT = BallbotParams()


def damping_ratio(p: BallbotParams = DEFAULT) -> float:
    """(k2 + d_rot,PCU) / (k2 + d_rot,VCU) from (C.3) and Table C.3: 1.66301 (O2)."""
    return (p.k2 + p.d_rot_pcu) / (p.k2 + p.d_rot_vcu)


def tilt_ratio() -> tuple[float, float]:
    """(b4/b3 of the x-input, the damping-column ratio) of (C.6)/(C.7) (O17).

    Stationary motion with zero tilt needs the x-motion's input column and the
    velocity column of A to be parallel in the (x_ddot, beta_ddot) rows:
    -9.1192/2.7525 = -3.31306 against -163.4155/49.3257 = -3.31299.
    """
    b = VCU_B[:, 2]
    return float(b[5] / b[2]), float(VCU_A[5, 2] / VCU_A[2, 2])


def planar_input(B: Array, pairs: tuple[tuple[int, int], ...] | None = None) -> Array:
    """B with its three wheel columns made exact 120-degree rotations of one column.

    The common-mode pitfall (docs/decisions.md §9): the printed columns are
    rotations of each other only to rounding (10.5299 against 2 * 5.2649), so
    u = [1, 1, 1] would push the robot with a singular value ~1e-4 and
    least-squares inputs would carry junk common modes. Averaging wheel k's
    column turned back by (k - 1) 120 deg gives b; the columns R_k b then sum
    to zero exactly (sum u = 0 only yaws) and the family is exactly
    rotation-symmetric. Changes entries by at most 1e-4 (relative 3e-5).
    ``pairs``: the planar pairs of B's rows (default: the 6-row VCU layout or
    the 8-row PCU layout by B's height).
    """
    B = np.asarray(B, dtype=float)
    n = B.shape[0]
    if pairs is None:
        pairs = PCU_PAIRS if n == 8 else VCU_PAIRS
    Rk = [rotation(k * 2.0 * np.pi / 3.0, pairs, n) for k in range(3)]
    b = sum(Rk[k].T @ B[:, k] for k in range(3)) / 3.0
    return np.stack([Rk[k] @ b for k in range(3)], axis=1)


def planar_matrices(d_rot: float, p: BallbotParams = DEFAULT) -> tuple[Array, Array]:
    """The planar model (A, B) on the PCU states (7.12) for a rotational damping d_rot.

    A: the stiffness entries of (C.4)/(C.6) and the damping entries of (C.6)
    scaled by (k2 + d_rot)/(k2 + d_rot,VCU), which reproduces (C.4) at
    d_rot,PCU within 1e-4 (O2); B: (C.5) rebuilt as [0_4x3; rows 3..6 of
    (C.7)], by ``planar_input``.
    """
    s = (p.k2 + float(d_rot)) / (p.k2 + p.d_rot_vcu)
    A = np.zeros((8, 8))
    A[:4, 4:] = np.eye(4)
    v = VCU_A[2:, :]  # rows x_ddot, y_ddot, alpha_ddot, beta_ddot over VCU states
    A[4:, 2:4] = v[:, 0:2]  # stiffness (tilt columns)
    A[4:, 4:] = s * v[:, 2:]  # damping (velocity and tilt-rate columns)
    B = np.zeros((8, 3))
    B[4:] = VCU_B[2:]
    return A, planar_input(B, PCU_PAIRS)


def pcu_model(p: BallbotParams = DEFAULT) -> tuple[Array, Array]:
    """Position unit (C.4)/(C.5): (A as printed, B rebuilt, ``planar_input``)."""
    return PCU_A.copy(), planar_matrices(p.d_rot_pcu, p)[1]


def vcu_model() -> tuple[Array, Array]:
    """Velocity unit (C.6)/(C.7): (A as printed, B by ``planar_input``)."""
    return VCU_A.copy(), planar_input(VCU_B, VCU_PAIRS)


def rotation(gamma: float | Array, pairs: tuple[tuple[int, int], ...], n: int) -> Array:
    """R(gamma): every planar pair of states turned by gamma, (n, n) or (K, n, n).

    The model at yaw gamma is (A, R(gamma) B) with the states in the inertial
    frame: A commutes with R (isotropic), and each wheel's input column turns
    with the body (7.24).
    """
    g = np.atleast_1d(np.asarray(gamma, dtype=float))
    R = np.zeros((g.size, n, n))
    idx = np.setdiff1d(np.arange(n), np.array(pairs).ravel())
    R[:, idx, idx] = 1.0
    c, s = np.cos(g), np.sin(g)
    for a, b in pairs:
        R[:, a, a] = c
        R[:, a, b] = -s
        R[:, b, a] = s
        R[:, b, b] = c
    return R[0] if np.ndim(gamma) == 0 else R


def wheel_angles(gamma: float) -> Array:
    """Azimuth of each omniwheel [rad]: wheel 1 in +x at gamma = 0, 120 deg apart."""
    return float(gamma) + np.array([0.0, 2.0, 4.0]) * np.pi / 3.0


def _a_fw(p: BallbotParams = DEFAULT) -> Array:
    """A~_FW of Prop. 7.2.1: column k, the torque axis of wheel k in the frame.

    Horizontal part cos(eta) d_k with d_k the direction of wheel k's planar
    push (column k of (C.7)'s x_ddot/y_ddot rows after ``planar_input``,
    normalised); vertical part sin(eta), the yaw share.
    """
    Bv = planar_input(VCU_B, VCU_PAIRS)[2:4]
    d = Bv / np.linalg.norm(Bv, axis=0)
    return np.vstack([np.cos(p.eta_w) * d, np.sin(p.eta_w) * np.ones((1, 3))])


def transformation(gamma: float, p: BallbotParams = DEFAULT) -> Array:
    """A~(gamma) = (A_IF^{0,gamma} A~_FW)^-1 A~_FW, (7.23)/(7.26), (3, 3).

    The transformation unit (7.22) s_u(gamma) = A~(gamma) s_u: the voltages
    at yaw gamma that move the robot as s_u moves it at gamma = 0; the common
    mode (yaw) passes unchanged. A_IF^{0,gamma} = R_z(gamma) (alpha = beta = 0).
    """
    c, s = np.cos(gamma), np.sin(gamma)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    A = _a_fw(p)
    return np.linalg.solve(Rz @ A, A)


def transformation_gain(samples: int = 3600, p: BallbotParams = DEFAULT) -> float:
    """max over gamma of the infinity-gain of A~(gamma) on sum u = 0 (Rmk 7.2.1).

    The inputs with sum 0 and |u_i| <= 1 form a hexagon; the gain is the
    largest |A~ u|_inf over its six vertices. Returns 2/sqrt(3) = 1.1547, so
    s_u_max = 11.3/1.1547 = 9.786 V (the thesis sets 9.75 V).
    """
    verts = np.array(
        [[1, -1, 0], [1, 0, -1], [0, 1, -1], [-1, 1, 0], [-1, 0, 1], [0, -1, 1]],
        dtype=float,
    ).T
    worst = 0.0
    for g in np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False):
        worst = max(worst, float(np.max(np.abs(transformation(g, p) @ verts))))
    return worst


def vcu_equilibria() -> tuple[Array, Array]:
    """(N, U): velocity-unit equilibria x* = N v, u* = U v, v = (x_dot*, y_dot*).

    Thm 6.4.1 with N close to [e3, e4] (7.18): A x* + B u* = 0 with sum u* = 0
    solved exactly. The printed numbers need a tilt of about 5.2e-5 rad per m/s
    for it (O17: b4/b3 = -3.31306 against 3.31299); x* = N v carries it.
    """
    A, B = vcu_model()
    # unknowns [alpha, beta, u1, u2, u3]; equations A x* + B u* = 0 and sum u = 0
    M = np.vstack([np.hstack([A[:, :2], B]), np.r_[0.0, 0.0, 1.0, 1.0, 1.0]])
    N = np.zeros((6, 2))
    U = np.zeros((3, 2))
    for k in range(2):
        rhs = -np.r_[A[:, 2 + k], 0.0]
        sol = np.linalg.lstsq(M, rhs, rcond=None)[0]
        N[:2, k] = sol[:2]
        N[2 + k, k] = 1.0
        U[:, k] = sol[2:]
    return N, U


def stationary_input(v: Array) -> Array:
    """u* of the velocity unit for a planar velocity v = (x_dot, y_dot) [V], (6.10a)."""
    return vcu_equilibria()[1] @ np.asarray(v, dtype=float)


def max_stationary_speed(
    u_limit: float = 8.0, samples: int = 3600
) -> tuple[float, float]:
    """(speed, heading): the largest speed every heading allows with |u*| <= u_limit.

    With u_limit = 8 V (Sec. 7.2.4) this is 0.7732 m/s (O1), bound by the
    y-direction (motor 1); the heading returned is the worst one [rad].
    """
    U = vcu_equilibria()[1]
    th = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    per = np.max(np.abs(U @ np.vstack([np.cos(th), np.sin(th)])), axis=0)  # V per m/s
    k = int(np.argmax(per))
    return float(u_limit / per[k]), float(th[k])


def yaw_matrices(d_rot: float, p: BallbotParams = DEFAULT) -> tuple[Array, Array]:
    """Yaw subsystem x3 = [gamma, psi_dot, gamma_dot] (12.7): (A3, b3), authored.

    Not printed in the thesis. From (C.3) with the wheel speed delta_dot =
    g (psi_dot - gamma_dot) and g = r_B sin(eta) / r_W (the wheel's contact
    radius about the vertical over its own radius, r_W assumed):
    M_i = k1 u_i - (k2 + d_rot) delta_dot; the ball spins by
    Theta_B psi_ddot = g sum M_i - d psi_dot, the body yaws by
    Theta_z gamma_ddot = -g sum M_i. Only sum u acts (b3 multiplies it).
    """
    g = p.r_B * np.sin(p.eta_w) / p.r_W
    c = 3.0 * (p.k2 + float(d_rot)) * g * g
    A3 = np.array(
        [
            [0.0, 0.0, 1.0],
            [0.0, (-c - p.d_spin) / p.Theta_B, c / p.Theta_B],
            [0.0, c / p.Theta_F_z, -c / p.Theta_F_z],
        ]
    )
    b3 = np.array([0.0, g * p.k1 / p.Theta_B, -g * p.k1 / p.Theta_F_z])
    return A3, b3


def vector_field(
    x: Array, u: Array, d_rot: float | Array, p: BallbotParams = DEFAULT
) -> Array:
    """x' for states x (N, 11) and motor voltages u (N, 3), batched.

    The planar part is ``planar_matrices(d_rot)`` with the input matrix turned
    by the yaw gamma (``rotation``); the yaw part ``yaw_matrices`` driven by
    sum u. ``d_rot`` is a scalar or one value per row.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    u = np.atleast_2d(np.asarray(u, dtype=float))
    out = np.zeros_like(x)
    d = np.broadcast_to(np.asarray(d_rot, dtype=float), (x.shape[0],))
    for dv in np.unique(d):
        rows = np.flatnonzero(d == dv)
        A, B = planar_matrices(float(dv), p)
        A3, b3 = yaw_matrices(float(dv), p)
        xp = x[np.ix_(rows, PCU_INDEX)]
        g = x[rows, 4]
        R = rotation(g, PCU_PAIRS, 8)
        out[np.ix_(rows, PCU_INDEX)] = xp @ A.T + np.einsum(
            "kij,jl,kl->ki", R, B, u[rows]
        )
        out[np.ix_(rows, YAW_INDEX)] = x[np.ix_(rows, YAW_INDEX)] @ A3.T + np.outer(
            u[rows].sum(axis=1), b3
        )
    return out
