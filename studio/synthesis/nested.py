"""Nested domains of attraction: Algorithm 4.2.1 with Lemma 4.2.1 (Sec. 4.2).

Level zeta (the outermost, largest and slowest DA) is an ordinary design
through Algorithm 3.2.1 (``pipeline.synthesize``). Then, for q = zeta-1 down to
1, each level gets its own T-S model on a UoD nested in the enclosing one
(4.5): x_max,q <= x_max,q+1, u_max,q <= u_max,q+1 (a UoD search range is capped
by the enclosing level's UoD), its own decay rate alpha_q and free gains
(co-design, Rmk 3.2.1/3.2.2), the DA LMIs plus the nesting LMI
Q_q < Q_{q+1} = (P_{q+1}/eta_{q+1})^-1 of Lemma 4.2.1 (errata: line 9 of the
printed algorithm reads Q_{q+1} < Q_q; eta_{0,q} = c = 1), max log det Q_q, and
then the level enlargement of Alg. 3.2.1 part 2 with the extra stop condition
min eig(P_q/eta_q - P_{q+1}/eta_{q+1}) > 0 (line 14).

Every level is a full ``Design`` with its own verification and verdict (the
verification re-checks the nesting LMI at eta0 and at the returned level); the
nested set's verdict is the worst of them, and "refuted" if a nesting margin
is not positive.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.synthesis import pipeline
from tsstudio.synthesis.design import VERDICTS, Design, DesignSpec, Progress
from tsstudio.synthesis.level import nesting_margin
from tsstudio.synthesis.solve import Backend

__all__ = [
    "LevelSpec",
    "NestedDesign",
    "NestedSpec",
    "level_spec",
    "nested_verdict",
    "nesting_margin",
    "synthesize_nested",
]


@dataclass(frozen=True, slots=True)
class LevelSpec:
    """One inner level q < zeta of Alg. 4.2.1.

    Attributes
    ----------
    alpha : decay rate alpha_q of the level, V' <= -alpha_q V (1/s).
    uod : fixed UoD premise -> bound (or (lo, hi)); None: the enclosing level's.
        Each bound must lie within the enclosing level's (4.5a).
    uod_search : premise -> (lo, hi), the UoD optimisation of Alg. 4.2.1 line 8
        (max det Q_q); hi is capped by the enclosing level's bound (4.5a).
    u_max, udot_max : (m,) limits of the level; None: the enclosing level's.
        Each must not exceed the enclosing level's (4.5b).
    gains : "co-design" (Rmk 3.2.2, the thesis's choice), "linear" (one gain for
        every vertex), "lqr" or an array.
    enlarge : run the level enlargement (Alg. 4.2.1 lines 12-16).
    """

    alpha: float
    uod: dict[str, float | tuple[float, float]] | None = None
    uod_search: dict[str, tuple[float, float]] = field(default_factory=dict)
    u_max: Array | None = None
    udot_max: Array | None = None
    gains: str | Array = "co-design"
    enlarge: bool = True


@dataclass(frozen=True, slots=True)
class NestedSpec:
    """A nested design: the outer level zeta and the inner levels zeta-1, ..., 1.

    ``inner`` runs outer to inner, as Alg. 4.2.1 does (q = zeta-1 first).
    """

    outer: DesignSpec
    inner: tuple[LevelSpec, ...]
    title: str = ""
    note: str = ""

    @property
    def zeta(self) -> int:
        """The number of nested sets."""
        return 1 + len(self.inner)

    @property
    def plant(self) -> str:
        return self.outer.plant

    def replace(self, **changes: object) -> NestedSpec:
        """Change fields; DesignSpec fields (samples, mc_runs, backend, ...) go to
        the outer level, which every inner level inherits them from."""
        mine = ("outer", "inner", "title", "note")
        own = {k: v for k, v in changes.items() if k in mine}
        rest = {k: v for k, v in changes.items() if k not in own}
        out = dataclasses.replace(self, **own)  # type: ignore[arg-type]
        if rest:
            out = dataclasses.replace(out, outer=out.outer.replace(**rest))
        return out


@dataclass(frozen=True, slots=True)
class NestedDesign:
    """The nested DAs X(P_1, eta_1) c ... c X(P_zeta, eta_zeta) (4.1).

    ``levels[0]`` is the innermost q = 1, ``levels[-1]`` the outermost q = zeta;
    ``nesting_margins[q-1]`` = min eig(P_q/eta_q - P_{q+1}/eta_{q+1}), q = 1..zeta-1
    (Table 4.1, last column). ``verdict`` is the worst level verdict, "refuted" if
    a nesting margin is not positive, "unverified" when the levels were not
    verified.
    """

    spec: NestedSpec
    levels: tuple[Design, ...]
    nesting_margins: tuple[float, ...]
    verdict: str
    reasons: tuple[str, ...] = ()

    @property
    def outer(self) -> Design:
        return self.levels[-1]

    def meets(self, required: str) -> bool:
        """The nested verdict is at least ``required`` (a name from VERDICTS)."""
        if self.verdict not in VERDICTS:
            return False
        return VERDICTS.index(self.verdict) >= VERDICTS.index(required)


def _bound(v: float | tuple[float, float]) -> float:
    """The symmetric extent of a UoD entry (the smaller side of (lo, hi))."""
    if np.isscalar(v):
        return abs(float(v))  # type: ignore[arg-type]
    lo, hi = v  # type: ignore[misc]
    return min(-float(lo), float(hi))


def _limits(
    value: Array | None, enclosing: Array | None, name: str, k: int
) -> Array | None:
    """A level's u_max / udot_max, checked against the enclosing level's (4.5b)."""
    if value is None:
        return None if enclosing is None else np.asarray(enclosing, dtype=float)
    v = np.atleast_1d(np.asarray(value, dtype=float))
    if enclosing is None:
        if name == "udot_max":
            raise SpecError(
                f"inner[{k}].udot_max: the outer level has no rate limit "
                "(the levels share one loop: set the outer level's udot_max)"
            )
        return v
    e = np.atleast_1d(np.asarray(enclosing, dtype=float))
    if v.shape != e.shape or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise SpecError(
            f"inner[{k}].{name} = {v.tolist()}: need {e.size} positive values"
        )
    if np.any(v > e * (1 + 1e-12)):
        raise SpecError(
            f"inner[{k}].{name} = {v.tolist()}: must not exceed the enclosing "
            f"level's {e.tolist()} (nested UoDs (4.5b))"
        )
    return v


def level_spec(
    nested: NestedSpec, k: int, enclosing: Design, drop_nesting: bool = False
) -> DesignSpec:
    """The DesignSpec of inner level ``nested.inner[k]`` (q = zeta-1-k) inside
    ``enclosing`` (the level q+1 as synthesised).

    Inherits plant, actuator, saturation, samples, Monte-Carlo settings and seed
    from the outer level; takes alpha, UoD, limits and gains from the LevelSpec;
    the controller blends on the level's own UoD (PDC, Thm 3.2.3) and the DA
    must lie in the enclosing level's (``nest_within``; ``drop_nesting`` leaves
    Lemma 4.2.1 out, to show what it does).
    """
    ls = nested.inner[k]
    where = f"inner[{k}]"
    if not np.isfinite(ls.alpha) or ls.alpha < 0:
        raise SpecError(f"{where}.alpha = {ls.alpha}: must be >= 0 (1/s)")
    outer_uod = enclosing.uod
    uod: dict[str, float | tuple[float, float]] = {}
    given = ls.uod if ls.uod is not None else {}
    for name in given:
        if name not in outer_uod:
            raise SpecError(
                f"{where}.uod.{name}: not a premise of the model; use "
                + ", ".join(outer_uod)
            )
    for name, (lo_o, hi_o) in outer_uod.items():
        if name in given:
            v = given[name]
            if np.isscalar(v):
                lo, hi = -abs(float(v)), abs(float(v))  # type: ignore[arg-type]
            else:
                lo, hi = float(v[0]), float(v[1])  # type: ignore[index]
            if not (lo_o - 1e-12 <= lo < hi <= hi_o + 1e-12):
                raise SpecError(
                    f"{where}.uod.{name} = [{lo:.4g}, {hi:.4g}]: must lie within the "
                    f"enclosing level's [{lo_o:.4g}, {hi_o:.4g}] (nested UoDs (4.5a))"
                )
            uod[name] = v
        else:
            uod[name] = (lo_o, hi_o)
    search: dict[str, tuple[float, float]] = {}
    for name, rng in ls.uod_search.items():
        if name not in outer_uod:
            raise SpecError(
                f"{where}.uod_search.{name}: not a premise of the model; use "
                + ", ".join(outer_uod)
            )
        lo, hi = float(rng[0]), float(rng[1])
        cap = _bound(outer_uod[name])
        hi = min(hi, cap)
        if not 0 < lo < hi:
            raise SpecError(
                f"{where}.uod_search.{name} = [{rng[0]}, {rng[1]}]: need 0 < lo < hi, "
                f"hi capped at the enclosing level's bound {cap:.4g} (4.5a)"
            )
        search[name] = (lo, hi)
        uod[name] = hi
    outer = enclosing.spec
    u_max = _limits(ls.u_max, outer.u_max, "u_max", k)
    udot_max = _limits(ls.udot_max, outer.udot_max, "udot_max", k)
    return outer.replace(
        uod=uod,
        uod_search=search,
        controller_uod=None,
        u_max=u_max,
        udot_max=udot_max,
        alpha=float(ls.alpha),
        gains=ls.gains,
        enlarge=bool(ls.enlarge),
        nest_within=None if drop_nesting else enclosing.P / enclosing.eta,
        title=f"level q = {nested.zeta - 1 - k} of {nested.zeta}",
        note="",
    )


def nested_verdict(levels: tuple[Design, ...], margins: tuple[float, ...]) -> str:
    """The nested set's verdict: the worst level verdict, "refuted" if a nesting
    margin is not positive (NaN included) or a level is unverified."""
    if any(not mg > 0 for mg in margins):
        return "refuted"
    if any(d.verification is None for d in levels):
        return "unverified"
    worst = min(VERDICTS.index(d.verification.verdict) for d in levels)  # type: ignore[union-attr]
    return VERDICTS[worst]


def synthesize_nested(
    spec: NestedSpec,
    backend: Backend | None = None,
    progress: Progress | None = None,
    verify: bool = True,
) -> NestedDesign:
    """Algorithm 4.2.1: the outer level by Alg. 3.2.1, then the inner levels.

    Each level is synthesised (and verified, with ``verify``) by
    ``pipeline.synthesize`` on its own DesignSpec (``level_spec``).
    """
    if not isinstance(spec, NestedSpec):
        raise SpecError("synthesize_nested: need a NestedSpec")
    if not spec.inner:
        raise SpecError("inner: a nested design needs zeta > 1 (at least one level)")
    total = spec.zeta

    def part(k: int) -> Progress | None:
        if progress is None:
            return None

        def say(phase: str, frac: float) -> None:
            q = total - k
            progress(f"level q = {q} of {total}: {phase}", (k + frac) / total)

        return say

    outer = pipeline.synthesize(
        spec.outer, backend=backend, progress=part(0), verify=verify
    )
    found = [outer]
    for k in range(len(spec.inner)):
        lspec = level_spec(spec, k, found[-1])
        found.append(
            pipeline.synthesize(
                lspec, backend=backend, progress=part(k + 1), verify=verify
            )
        )
    levels = tuple(reversed(found))
    margins = tuple(
        nesting_margin(a.P, a.eta, b.P, b.eta)
        for a, b in zip(levels[:-1], levels[1:], strict=True)
    )
    verdict = nested_verdict(levels, margins)
    reasons: list[str] = []
    for q, mg in enumerate(margins, start=1):
        reasons.append(
            f"nesting q = {q} in {q + 1}: min eig(P_q/eta_q - P_q+1/eta_q+1) = "
            f"{mg:.3g} " + ("(nested)" if mg > 0 else "(NOT nested)")
        )
    for q, d in enumerate(levels, start=1):
        if d.verification is not None:
            reasons.append(f"level q = {q}: {d.verification.verdict}")
    if progress is not None:
        progress("done", 1.0)
    return NestedDesign(spec, levels, margins, verdict, tuple(reasons))
