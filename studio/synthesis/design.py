"""What to synthesise and what comes out: DesignSpec, Design and their parts (Ch. 2-3).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.lmi.setpoint import (
    DAData,
    DASolution,
)
from tsstudio.lmi.symmetry import Symmetry
from tsstudio.model.tsmodel import TSModel
from tsstudio.sim.loop import ClosedLoop

__all__ = [
    "Design",
    "DesignSpec",
    "LevelInfo",
    "Proof",
    "Progress",
    "SolverInfo",
    "Synthesis",
    "VERDICTS",
    "Verification",
    "state_limits",
]


Progress = Callable[[str, float], None]


@dataclass(frozen=True, slots=True)
class DesignSpec:
    """What to synthesise. Units SI; angles in rad.

    Attributes
    ----------
    plant : str
        Registry name, or "ts-vertices" with ``vertices_A``/``vertices_B``.
    uod : dict premise -> bound
        Symmetric UoD bound per premise (or (lo, hi)).
    u_max : (m,) amplitude limits; udot_max : (m,) rate limits or None.
    tau : (m,) actuator inverse time constants, used with ``udot_max``
        (default 1000 1/s, docs/decisions.md §3.1).
    x_max : dict state -> bound, physical limits (3.5a), Rmk 3.2.1.
    alpha : decay rate, V' <= -alpha V.
    gains : "co-design", "linear", "lqr" or an array (r, m, n) / (r, m, n + m) of F_j.
        "co-design": one gain F_j per vertex (PDC) designed with the DA (Rmk
        3.2.2); "linear": one gain F for every vertex, u = F x, designed with
        the DA (Sec. 12.3, (12.21): "we search for a linear control law").
    saturation : "over" (over-saturating DA) or "avoid" (Prop. 3.2.1 / (2.46)).
    pairs : "auto", "diagonal" (i = j, Thm 2.2.3/3.2.3) or "all" (Thm 2.2.2/3.2.2).
    uod_in_lmi : add the UoD boxes (3.5a) (Thm 3.2.1); off only to replay Ch. 2.
    controller_uod : UoD of the controller's premise when it differs
        (fixed PDC gains designed on another UoD, Alg. 3.2.1).
    uod_search : premise -> (lo, hi) range for Alg. 3.2.1 part 1, or empty.
    enlarge : run Alg. 3.2.1 part 2 (level enlargement on the nonlinear plant).
    nest_within : (n, n) or None, P_{q+1} / eta_{q+1} of the enclosing level of
        a nested design (Alg. 4.2.1): the DA LMIs get Q < (P_{q+1}/eta_{q+1})^-1
        (Lemma 4.2.1) and the enlargement stops before min eig(P/eta -
        nest_within) <= 0. Set by ``tsstudio.synthesis.nested``.
    vertex_groups : tuple of vertex tuples, or None
        For a "ts-vertices" plant: the vertex sets that can be active together
        (triangular LO memberships over one premise: neighbours only; over a
        periodic premise the last core neighbours the first). With them
        ``pairs="auto"`` takes the pairs (i, j) within a group (PDC), the
        verification checks exactly those and samples blends of one group.
        None: any combination of vertices (Thm 2.2.2/3.2.2 with all pairs).
    symmetry : Symmetry or None
        An invariance of the vertex family (``tsstudio.lmi.symmetry``):
        A_sigma(i) = G A_i G^-1, B_sigma(i) = G B_i, F_sigma(j) = F_j G^-1,
        G-invariant boxes. The DA problem (Prop. 3.2.1 / (3.24)-(3.25) or
        Thm 3.2.2/3.2.3) is then solved exactly on one pair and one controller
        per orbit with a G-invariant Q (the averaging argument); checked
        (SpecError naming design.symmetry when the family is not invariant).
        The verification still checks every needed pair.
    """

    plant: str
    uod: dict[str, float | tuple[float, float]]
    u_max: Array
    alpha: float = 0.0
    udot_max: Array | None = None
    tau: Array | None = None
    x_max: dict[str, float] = field(default_factory=dict)
    gains: str | Array = "co-design"
    lqr_Q: Array | None = None
    lqr_R: Array | None = None
    saturation: str = "over"
    pairs: str = "auto"
    uod_in_lmi: bool = True
    controller_uod: dict[str, float | tuple[float, float]] | None = None
    uod_search: dict[str, tuple[float, float]] = field(default_factory=dict)
    enlarge: bool = False
    level_step: float = 0.01
    samples: int = 100_000
    mc_runs: int = 1000
    mc_t_end: float = 10.0
    seed: int = 0
    backend: str = "auto"
    vertices_A: Array | None = None
    vertices_B: Array | None = None
    state_names: tuple[str, ...] = ()
    title: str = ""
    note: str = ""
    nest_within: Array | None = None
    vertex_groups: tuple[tuple[int, ...], ...] | None = None
    symmetry: Symmetry | None = None

    def replace(self, **changes: object) -> DesignSpec:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True, slots=True)
class SolverInfo:
    name: str
    status: str
    native_status: str
    build_s: float
    solve_s: float
    iterations: int
    rescaled: bool
    lmi_count: int
    reduced_from: int = 0
    """Blocks of the full problem when a symmetry reduction was solved
    (``lmi_count`` of them were); 0: no reduction."""


@dataclass(frozen=True, slots=True)
class LevelInfo:
    """Algorithm 3.2.1 bookkeeping."""

    eta0: float
    eta: float
    samples: int
    step: float
    stop: str
    uod_trace: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True, slots=True)
class Synthesis:
    """One solved DA problem (before enlargement and verification)."""

    model: TSModel
    data: DAData
    sol: DASolution
    solver: SolverInfo
    uod: dict[str, tuple[float, float]]
    controller_uod: dict[str, tuple[float, float]]
    notes: tuple[str, ...]
    W: Array
    """The state scaling the final solve used (x = W x')."""
    families: dict[str, int]
    """LMI count per family of the solved problem."""
    controller: TSModel
    """The model whose blending the controller uses (the model itself under PDC)."""

    @property
    def det_Q(self) -> float:
        return float(np.linalg.det(self.sol.Q))


VERDICTS = ("refuted", "sample-backed", "certified")
"""The three verdicts, weakest first (architecture: what "certified" means)."""


@dataclass(frozen=True, slots=True)
class Proof:
    """The proof half of a verification (check (a), the bounds, the model's
    exactness and the box cover), known before the sampled checks run.

    ``verdict`` is what the proof alone decides: "certified" (the sampled checks
    that follow can only contradict it, which would expose a fault in the proof
    or the integrator, and then the final verdict is "refuted"), "refuted" (the
    nesting already has a counterexample) or None (no proof: the final verdict,
    sample-backed or refuted, waits for the samples and the runs).
    """

    certified: bool
    certified_level: float
    """The largest level eta with a proof (0: none)."""
    min_margin: float
    binding: str
    lmi_checked: int
    lmi_ok: bool
    bounds_proven: bool
    reasons: tuple[str, ...]
    counterexample: tuple[float, ...] | None = None
    """A state outside the enclosing level's DA (the nesting fails), or None."""

    @property
    def verdict(self) -> str | None:
        if self.counterexample is not None:
            return "refuted"
        return "certified" if self.certified else None


@dataclass(frozen=True, slots=True)
class Verification:
    """The graded verdict on a Design and the evidence behind it.

    ``verdict`` is "certified" (a proof: every needed LMI holds with margin at
    the returned point, the bounds of the nonlinearities are proven and the DA
    lies where the T-S model is exact, up to ``certified_level``),
    "sample-backed" (no proof, but every V' sample and Monte-Carlo run of the
    nonlinear plant passes) or "refuted" (``counterexample`` is a state where
    a claim fails). ``reasons`` says in words what holds and what does not.
    """

    certificate_ok: bool
    """The proof holds: LMIs with margin, proven bounds, DA where the model is exact."""
    min_margin: float
    binding: str
    lmi_checked: int
    vdot_ok: bool
    """Every V' sample keeps the claim: V' <= -alpha V up to eta0, V' < 0 beyond."""
    vdot_samples: int
    vdot_max_ratio: float
    mc_runs: int
    mc_violations: int
    mc_details: dict[str, int] = field(default_factory=dict)
    mc_t_end: float = 0.0
    verdict: str = "refuted"
    reasons: tuple[str, ...] = ()
    certified_level: float = 0.0
    """The largest level eta with a proof (0: none)."""
    counterexample: tuple[float, ...] | None = None
    """A state where a claim fails (refuted only): a V' sample or a run's start."""
    lmi_ok: bool = False
    """Every needed LMI holds with margin at the returned point (the LMIs alone)."""
    bounds_proven: bool = False
    """The sector bounds of every nonlinearity are enclosed by interval arithmetic."""

    @property
    def ok(self) -> bool:
        """Not refuted: certified or sample-backed."""
        return self.verdict != "refuted"

    def meets(self, required: str) -> bool:
        """The verdict is at least ``required`` (a name from VERDICTS)."""
        return VERDICTS.index(self.verdict) >= VERDICTS.index(required)

    def summary(self) -> str:
        mc = f"{self.mc_violations} of {self.mc_runs} Monte-Carlo runs violated"
        return (
            f"{self.verdict}: LMI margin {self.min_margin:.2g} ({self.binding}), "
            f"certified level {self.certified_level:.4g}, "
            f"V' claim on {self.vdot_samples} samples: "
            f"{'holds' if self.vdot_ok else 'FAILS'} "
            f"(max V'/V = {self.vdot_max_ratio:.3g}), {mc}"
        )


@dataclass(frozen=True, slots=True)
class Design:
    """A synthesised, verified set-point design; DA = {x : x^T P x <= eta}."""

    spec: DesignSpec
    P: Array
    eta: float
    gains: Array
    H: Array | None
    J: Array | None
    alpha: float
    uod: dict[str, tuple[float, float]]
    controller_uod: dict[str, tuple[float, float]]
    state_names: tuple[str, ...]
    solver: SolverInfo
    level: LevelInfo
    families: dict[str, int]
    notes: tuple[str, ...]
    verification: Verification | None = None
    loop: ClosedLoop | None = None
    """The nonlinear closed loop the design was verified on (not serialised)."""
    model: TSModel | None = None
    """The T-S model of the LMIs (not serialised)."""
    synthesis: Synthesis | None = None
    """The solved LMI problem behind the design (not serialised): what ``verify``
    re-checks, so a verification never solves the problem again."""

    @classmethod
    def of(
        cls,
        syn: Synthesis,
        spec: DesignSpec,
        P: Array,
        level: LevelInfo,
        loop: ClosedLoop,
        alpha: float | None = None,
    ) -> Design:
        """The (unverified) Design of a solved synthesis at the level ``level.eta``.

        The one place a Design is assembled from a Synthesis (pipeline, switched
        Lyapunov designs); ``alpha`` defaults to ``spec.alpha``.
        """
        return cls(
            spec=spec,
            P=P,
            eta=level.eta,
            gains=syn.sol.F,
            H=syn.sol.H,
            J=syn.sol.J,
            alpha=float(spec.alpha if alpha is None else alpha),
            uod=syn.uod,
            controller_uod=syn.controller_uod,
            state_names=syn.model.state_names,
            solver=syn.solver,
            level=level,
            families=syn.families,
            notes=syn.notes,
            loop=loop,
            model=syn.model,
            synthesis=syn,
        )

    @property
    def Q(self) -> Array:
        """Q = eta P^-1 in plant coordinates."""
        return self.eta * np.linalg.inv(self.P)

    @property
    def det_Q(self) -> float:
        return float(np.linalg.det(self.Q))

    def uod_text(self) -> str:
        """The UoD (Def. 2.1.1) as text: "|x1| <= 0.81" (symmetric) or
        "x1 in [lo, hi]", one per premise ("-" for none)."""
        parts = [
            f"|{k}| <= {hi:.4g}" if abs(lo + hi) <= 1e-12 * max(1.0, abs(hi))
            else f"{k} in [{lo:.4g}, {hi:.4g}]"
            for k, (lo, hi) in self.uod.items()
        ]  # fmt: skip
        return ", ".join(parts) or "-"


def state_limits(
    x_max: dict[str, float], state_names: tuple[str, ...]
) -> dict[int, float]:
    """State index -> bound of the physical limits |x_i| <= x_i,max, (3.5a), Rmk 3.2.1.

    Raises SpecError naming the field when a limit names no state.
    """
    out: dict[int, float] = {}
    for name, bound in x_max.items():
        if name not in state_names:
            raise SpecError(
                f"x_max.{name}: not a state of the model; use one of "
                + ", ".join(state_names)
            )
        out[state_names.index(name)] = float(bound)
    return out
