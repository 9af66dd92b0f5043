"""Switched controllers, multiple Lyapunov functions (Sec. 4.3, Sec. 7.1.2, Table 7.1).

A :class:`SwitchedSpec` names fixed LQR controllers (Table 7.1: one LQR per
vertex subsystem (7.4), padded with a zero for the actuator state) and
Lyapunov functions each common to a set of them (Exp. III: V1 for Sigma^1,
Sigma^2; V2 = x^T P2 x for Sigma^2, Sigma^3, erratum P-6; V3 = x_check^T P3
x_check for Sigma_check^4 and Sigma_check^1 on the integrator-augmented state).
Each V_k is one max-det DA problem (2.42) whose LMIs hold for every member's
fixed gains with one Q (``tsstudio.lmi.common``), solved or proven infeasible
by the cascade of ``synthesis.solve`` (a Farkas ray confirmed in numpy), and
verified per member controller by ``synthesis.verify`` (own verdict each).

The integrator (a reconstruction, docs/decisions.md §8.4 item 2): the extra state
xi with xi' = (x - x_t) - leak xi, appended to the plant states, so a loop
state is [phi, x, x_dot, phi_dot, xi, u]. The thesis's Sigma_check^1 (Sigma^1
plus the row h^T = [0, 1, 0, 0] and a zero column) has the eigenvalue 0, so no
quadratic V with V' < 0 exists for it; a leak > 0 (only where the controller
does not use xi) moves that eigenvalue to -leak and leaves the plant states'
dynamics exactly those of Sigma^1. The integrator-enhanced controller (Q_check,4)
runs with leak 0 (a pure integrator, type-2 loop for the ramp). The default
leak is 15 1/s, the value of §8.4 item 2 (leak 1 and 2 leave V3 infeasible).

Re-used, not copied: the model is ``solve.build_model`` (with the integrator
plant), the per-vertex LQR ``gains.lqr_gains`` (on the first n_use states),
the solve/prove cascade ``solve.cascade`` with ``lmi.common.common_problem``
as its problem builder.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import InfeasibleError, NumericallyHardError, SpecError
from tsstudio.lmi.backends import get_backend
from tsstudio.lmi.common import common_problem, decode_common
from tsstudio.lmi.problem import LMIProblem, LMISolution
from tsstudio.lmi.setpoint import DAData, branches
from tsstudio.model.tsmodel import TSModel
from tsstudio.plants.base import Plant
from tsstudio.plants.registry import get_plant
from tsstudio.synthesis import verify as verify_mod
from tsstudio.synthesis.design import (
    VERDICTS,
    Design,
    DesignSpec,
    LevelInfo,
    SolverInfo,
    Synthesis,
)
from tsstudio.synthesis.gains import lqr_gains
from tsstudio.synthesis.solve import (
    FIXED_GAIN_PROOF,
    Backend,
    Cascade,
    build_loop,
    build_model,
    cascade,
    diagnose,
    diagonal_scaling,
    lyapunov_pairs,
    state_boxes,
)

__all__ = [
    "ControllerSpec",
    "JointCheck",
    "LyapunovDesign",
    "LyapunovSpec",
    "SwitchedDesign",
    "SwitchedSpec",
    "common_lyapunov",
    "integrator_plant",
    "switched_gains",
    "synthesize_switched",
]


@dataclass(frozen=True, slots=True)
class ControllerSpec:
    """One fixed controller of Table 7.1: LQR per vertex (7.4), R from the base spec.

    ``lqr_Q`` is (n, n) on the plant states, or (n + 1, n + 1) on [x, xi] when
    ``integrator`` is set (Q_check,4 on x_check = [x, int (x - x_t) dt]).
    """

    name: str
    lqr_Q: Array
    integrator: bool = False
    note: str = ""


@dataclass(frozen=True, slots=True)
class LyapunovSpec:
    """A Lyapunov function common to some controllers (indices into the spec's).

    On the integrator-augmented state when ``integrator`` (every member then runs
    with the integrator state; members that do not use it get ``leak``).
    """

    name: str
    controllers: tuple[int, ...]
    alpha: float
    integrator: bool = False
    note: str = ""

    def __post_init__(self) -> None:
        if len(self.controllers) == 0:
            raise SpecError(
                f"switched.lyapunov.{self.name}.controllers: give at least one "
                "controller index"
            )
        if len(set(self.controllers)) != len(self.controllers):
            raise SpecError(
                f"switched.lyapunov.{self.name}.controllers: "
                f"{list(self.controllers)} repeats an index"
            )
        try:
            a = float(self.alpha)
        except (TypeError, ValueError):
            a = float("nan")
        if not (np.isfinite(a) and a >= 0):
            raise SpecError(
                f"switched.lyapunov.{self.name}.alpha = {self.alpha!r}: must be a "
                "finite decay rate >= 0 (1/s)"
            )


@dataclass(frozen=True, slots=True)
class SwitchedSpec:
    """Controllers, Lyapunov functions and the shared plant / limits.

    ``base`` gives the plant, UoD, u_max, u_dot_max, tau, R_LQR, the verification
    effort (samples, mc_runs, mc_t_end) and the backend; its gains/alpha are unused.
    ``leak`` is the integrator's leak (1/s) where the controller ignores xi.
    """

    base: DesignSpec
    controllers: tuple[ControllerSpec, ...]
    lyapunov: tuple[LyapunovSpec, ...]
    leak: float = 15.0
    """15 1/s: docs/decisions.md §8.4 item 2 (V3 is infeasible at leak 1 and 2;
    4 ... 25 feasible, 15 the largest reach along x; 30 and more infeasible)."""
    joint_alpha: float = 0.0
    """Decay rate at which the all-controller common P is sought (0: any V' < 0)."""
    title: str = ""
    note: str = ""

    def __post_init__(self) -> None:
        if not self.controllers:
            raise SpecError("switched.controllers: give at least one controller")
        if not self.lyapunov:
            raise SpecError("switched.lyapunov: give at least one Lyapunov function")
        for lv in self.lyapunov:
            if len(lv.controllers) == 0:
                raise SpecError(
                    f"switched.lyapunov.{lv.name}.controllers: give at least one "
                    "controller index"
                )
            for j in lv.controllers:
                if not 0 <= j < len(self.controllers):
                    raise SpecError(
                        f"switched.lyapunov.{lv.name}.controllers: index {j} is not "
                        f"in 0..{len(self.controllers) - 1}"
                    )
                if self.controllers[j].integrator and not lv.integrator:
                    raise SpecError(
                        f"switched.lyapunov.{lv.name}: controller "
                        f"{self.controllers[j].name} uses the integrator; set "
                        "integrator=True"
                    )
            if not (np.isfinite(lv.alpha) and lv.alpha >= 0):
                raise SpecError(
                    f"switched.lyapunov.{lv.name}.alpha = {lv.alpha!r}: must be a "
                    "finite decay rate >= 0 (1/s)"
                )
        if not (np.isfinite(self.leak) and self.leak > 0):
            raise SpecError(
                f"switched.leak = {self.leak!r}: must be finite and > 0 (1/s)"
            )
        if not (np.isfinite(self.joint_alpha) and self.joint_alpha >= 0):
            raise SpecError(
                f"switched.joint_alpha = {self.joint_alpha!r}: must be a finite "
                "decay rate >= 0 (1/s)"
            )


@dataclass(frozen=True, slots=True)
class LyapunovDesign:
    """V_k = x^T P x common to ``controllers``: one Design per member controller.

    Every member Design has the same P and eta and its own verification (the
    member's gains, auxiliary gains H, J and closed loop); ``verdict`` is the
    worst of them.
    """

    name: str
    controllers: tuple[int, ...]
    P: Array
    eta: float
    alpha: float
    integrator: bool
    designs: tuple[Design, ...]
    verdict: str
    solver: SolverInfo

    @property
    def det_Q(self) -> float:
        return float(np.linalg.det(self.eta * np.linalg.inv(self.P)))


@dataclass(frozen=True, slots=True)
class JointCheck:
    """Is there one P for all controllers? ``status`` "infeasible" only with a proof."""

    status: str
    """"infeasible" (proof), "feasible" or "numerically hard"."""
    message: str
    alpha: float
    certificate: str = ""
    """The numpy check of the Farkas ray (its summary), when proven."""


@dataclass(frozen=True, slots=True)
class SwitchedDesign:
    spec: SwitchedSpec
    gains: tuple[Array, ...]
    """Per controller, (r, m, n_loop) on the switched run's loop state [x, xi, u]."""
    lyapunov: tuple[LyapunovDesign, ...]
    joint: JointCheck | None
    plant: Plant
    """The integrator-augmented plant (states x, then xi), leak 0."""
    state_names: tuple[str, ...]
    verdict: str
    """The worst verdict over the Lyapunov functions (the switched run adds its own)."""
    notes: tuple[str, ...] = field(default_factory=tuple)


# -- the integrator ------------------------------------------------------------
def integrator_plant(plant: Plant, position: int, leak: float = 0.0) -> Plant:
    """The plant with xi' = x_position - leak * xi appended (a controller state).

    Sec. 7.1.2: x_check = [x, int x dt]; the row h^T = e_position (h^T = [0, 1,
    0, 0] for the pendulum), a zero column, and -leak on the diagonal. In a
    run about a set point x_t the simulator integrates x - x_t (the error), so
    the state is the integral of the position error; at the origin both agree.
    """
    n = plant.n
    if not 0 <= position < n:
        raise SpecError(f"integrator position index {position} not in 0..{n - 1}")

    def A_of(th: Array) -> Array:
        A = plant.A_of(th)
        out = np.zeros((A.shape[0], n + 1, n + 1))
        out[:, :n, :n] = A
        out[:, n, position] = 1.0
        out[:, n, n] = -leak
        return out

    def B_of(th: Array) -> Array:
        B = plant.B_of(th)
        out = np.zeros((B.shape[0], n + 1, B.shape[2]))
        out[:, :n] = B
        return out

    def f(x: Array, u: Array) -> Array:
        out = np.empty((x.shape[0], n + 1))
        out[:, :n] = plant.vector_field(x[:, :n], u)
        out[:, n] = x[:, position] - leak * x[:, n]
        return out

    N = plant.equilibrium_basis
    return Plant(
        name=f"{plant.name}+integrator",
        title=f"{plant.title} with an integrator of {plant.state_names[position]}",
        source=plant.source + "; integrator state of Sec. 7.1.2",
        state_names=(*plant.state_names, "xi"),
        state_units=(*plant.state_units, f"{plant.state_units[position]} s"),
        input_names=plant.input_names,
        input_units=plant.input_units,
        premise_names=plant.premise_names,
        nonlinearities=plant.nonlinearities,
        A_of=A_of,
        B_of=B_of,
        f=f,
        params=plant.params,
        vertex_order=plant.vertex_order,
        equilibrium_basis=None
        if N is None
        else np.vstack([N, np.zeros((1, N.shape[1]))]),
    )


def switched_gains(spec: SwitchedSpec, plant: Plant | None = None) -> tuple[Array, ...]:
    """Per controller, F_j (r, m, n + 2) on [x, xi, u] (zeros where unused)."""
    base = spec.base
    plant = plant or get_plant(base.plant)
    iplant = integrator_plant(plant, _position(plant))
    model = build_model(base, plant=iplant)
    out = []
    for c in spec.controllers:
        Q = np.asarray(c.lqr_Q, dtype=float)
        n_use = plant.n + (1 if c.integrator else 0)
        if Q.shape != (n_use, n_use):
            raise SpecError(
                f"switched.controllers.{c.name}.lqr_Q has shape {list(Q.shape)}; "
                f"expected [{n_use}, {n_use}]"
            )
        out.append(lqr_gains(base.replace(lqr_Q=Q), model, model.n, n_use=n_use))
    return tuple(out)


def _position(plant: Plant) -> int:
    N = plant.equilibrium_basis
    if N is None or N.shape[1] != 1:
        raise SpecError(
            f"plant {plant.name}: the integrator needs a one-dimensional "
            "equilibrium basis (Thm 6.4.1) to know which state it integrates"
        )
    return int(np.argmax(np.abs(N[:, 0])))


# -- one common Lyapunov function ---------------------------------------------------
def _member_data(base: DesignSpec, model: TSModel, F: Array, alpha: float) -> DAData:
    act = model.actuator
    return DAData(
        A=model.A,
        B=model.B,
        u_max=np.asarray(base.u_max, dtype=float),
        gains=F,
        saturation=base.saturation,
        pairs=lyapunov_pairs(base, model),
        boxes=state_boxes(base, model),
        alpha=float(alpha),
        K=None if act is None else act.K,
        tau=None if act is None else act.tau,
        udot_max=None if act is None else np.asarray(base.udot_max, dtype=float),
    )


def _solve_common(
    datas: list[DAData], W0: Array, backend: Backend
) -> tuple[LMISolution, Array, LMIProblem, Cascade]:
    """``solve.cascade`` on the merged problem (``lmi.common.common_problem``).

    The same steps as one DA (docs/decisions.md §4.y): InfeasibleError only
    with a ray numpy confirmed or when a member's fixed gain cannot reach
    alpha (``solve.diagnose``'s eigenvalue test: then no Q serves that member,
    so none serves all); NumericallyHardError when everything stalls.
    """

    def explain(
        sol: LMISolution, proof: str | None, tried: Sequence[str]
    ) -> tuple[str, bool]:
        head = f"no common Lyapunov function for {len(datas)} controllers: "
        for k, d in enumerate(datas):
            msg = diagnose(d, sol, proof=proof)
            if msg.startswith(FIXED_GAIN_PROOF):
                attempts = f"; tried: {'; '.join(tried)}" if tried else ""
                return f"{head}controller {k + 1}: {msg}{attempts}", True
        if sol.status == "infeasible" and proof:
            what = f"infeasible (certificate checked: {proof})"
        else:
            what = "numerically hard, not shown infeasible"
        n_blocks = sum(len(d.pairs) * len(branches(d)) for d in datas)
        return (
            f"{head}{what} at alpha={datas[0].alpha:g} ({n_blocks} Lyapunov "
            f"blocks over the members); tried: {'; '.join(tried)}. Lower alpha, "
            "shrink the UoD, or change the gains",
            False,
        )

    return cascade(lambda W: common_problem(datas, W), W0, backend, explain)


def common_lyapunov(
    base: DesignSpec,
    models: list[TSModel],
    gains: list[Array],
    alpha: float,
    backend: Backend | None = None,
) -> tuple[Array, list[Synthesis]]:
    """One Q for every (model, gains) member: Q and a Synthesis per member.

    Raises InfeasibleError (with a confirmed ray) or NumericallyHardError.
    """
    backend = backend or get_backend(base.backend)
    datas = [
        _member_data(base, m, F, alpha) for m, F in zip(models, gains, strict=True)
    ]
    if not models:
        raise SpecError("common_lyapunov: give at least one (model, gains) member")
    W0 = diagonal_scaling(models[0], datas[0].boxes, datas[0].u_max)
    sol, W, problem, log = _solve_common(datas, W0, backend)
    decoded = decode_common(datas, W, sol.values)
    fams: dict[str, int] = {}
    for b in problem.blocks:
        fams[b.family] = fams.get(b.family, 0) + 1
    info = SolverInfo(
        name=sol.solver,
        status=sol.status,
        native_status=sol.native_status,
        build_s=log.build_s,
        solve_s=log.solve_s,
        iterations=sol.iterations,
        rescaled=not np.array_equal(W, W0),
        lmi_count=len(problem.blocks),
    )
    notes = ("LMI solve: " + "; ".join(log.tried),) if log.escalated else ()
    syns = []
    for m, d, ds in zip(models, datas, decoded, strict=True):
        uod = {k: (float(a), float(b)) for k, (a, b) in m.uod.items()}
        syns.append(Synthesis(m, d, ds, info, uod, uod, notes, W, fams, m))
    return decoded[0].Q, syns


def _lyapunov_design(
    spec: SwitchedSpec,
    lv: LyapunovSpec,
    plant: Plant,
    gains: tuple[Array, ...],
    backend: Backend,
    verify: bool,
    progress: Callable[[str, float], None] | None,
) -> LyapunovDesign:
    base = spec.base
    pos = _position(plant)
    models, Fs = [], []
    for j in lv.controllers:
        c = spec.controllers[j]
        if lv.integrator:
            leak = 0.0 if c.integrator else spec.leak
            models.append(build_model(base, plant=integrator_plant(plant, pos, leak)))
            Fs.append(gains[j])
        else:
            models.append(build_model(base, plant=plant))
            Fs.append(np.delete(gains[j], plant.n, axis=2))  # drop the xi column
    Q, syns = common_lyapunov(base, models, Fs, lv.alpha, backend)
    P = np.linalg.inv(Q)
    P = 0.5 * (P + P.T)
    designs = []
    for j, syn in zip(lv.controllers, syns, strict=True):
        c = spec.controllers[j]
        dspec = base.replace(
            gains=syn.data.gains,
            alpha=lv.alpha,
            title=f"{lv.name} with {c.name}",
            note=f"{lv.name} common to "
            + ", ".join(spec.controllers[k].name for k in lv.controllers),
        )
        loop = build_loop(syn, dspec)
        level = LevelInfo(
            eta0=1.0, eta=1.0, samples=0, step=base.level_step, stop="not run"
        )
        d = Design.of(syn, dspec, P, level, loop, alpha=lv.alpha)
        if verify:
            if progress is not None:
                progress(f"verification of {lv.name} with {c.name}", 0.5)
            ver = verify_mod.verify(d, syn, loop)
            d = dataclasses.replace(d, verification=ver)
        designs.append(d)
    verdicts = [d.verification.verdict for d in designs if d.verification is not None]
    verdict = min(verdicts, key=VERDICTS.index) if verdicts else "not verified"
    return LyapunovDesign(
        name=lv.name,
        controllers=lv.controllers,
        P=P,
        eta=1.0,
        alpha=float(lv.alpha),
        integrator=lv.integrator,
        designs=tuple(designs),
        verdict=verdict,
        solver=syns[0].solver,
    )


def joint_check(
    spec: SwitchedSpec,
    plant: Plant,
    gains: tuple[Array, ...],
    backend: Backend | None = None,
) -> JointCheck:
    """Seek ONE P for every controller on the integrator state (leaky where unused).

    Sec. 7.1.2: "no common Lyapunov function for all of the closed-loop T-S
    system could have been found". "infeasible" is reported only with a Farkas
    ray numpy confirmed (``synthesis.solve``'s rule).
    """
    base = spec.base
    pos = _position(plant)
    models = [
        build_model(
            base,
            plant=integrator_plant(plant, pos, 0.0 if c.integrator else spec.leak),
        )
        for c in spec.controllers
    ]
    try:
        Q, _ = common_lyapunov(base, models, list(gains), spec.joint_alpha, backend)
    except InfeasibleError as err:
        cert = err.certificate.summary() if err.certificate is not None else ""
        return JointCheck("infeasible", str(err), spec.joint_alpha, cert)
    except NumericallyHardError as err:
        return JointCheck("numerically hard", str(err), spec.joint_alpha)
    return JointCheck(
        "feasible",
        f"a common P exists at alpha = {spec.joint_alpha:g} (det Q = "
        f"{np.linalg.det(Q):.4g})",
        spec.joint_alpha,
    )


def synthesize_switched(
    spec: SwitchedSpec,
    backend: Backend | None = None,
    progress: Callable[[str, float], None] | None = None,
    verify: bool = True,
    joint: bool = True,
) -> SwitchedDesign:
    """The controllers of the spec, each Lyapunov function (a Design per member,
    verified), and the all-controller check (``joint``)."""
    base = spec.base
    backend = backend or get_backend(base.backend)
    plant = get_plant(base.plant)
    gains = switched_gains(spec, plant)
    lyap = []
    for k, lv in enumerate(spec.lyapunov):
        if progress is not None:
            progress(f"{lv.name}: common DA LMIs", k / max(len(spec.lyapunov), 1))
        lyap.append(_lyapunov_design(spec, lv, plant, gains, backend, verify, progress))
    jc = joint_check(spec, plant, gains, backend) if joint else None
    verdicts = [lv.verdict for lv in lyap if lv.verdict in VERDICTS]
    verdict = min(verdicts, key=VERDICTS.index) if verdicts else "not verified"
    iplant = integrator_plant(plant, _position(plant))
    names = (*iplant.state_names, *plant.input_names)
    return SwitchedDesign(
        spec=spec,
        gains=gains,
        lyapunov=tuple(lyap),
        joint=jc,
        plant=iplant,
        state_names=names,
        verdict=verdict,
    )
