"""Recurrent fuzzy systems (2.1)-(2.4) and the switched RFS (5.7)-(5.10).

Three pieces:

* ``Partition``: the linguistic values of one crisp signal, trapezoids (triangles
  and rectangles as special cases) with the convex-sum property (2.3), defined by
  their core points as in Fig. 2.2.
* ``RecurrentFuzzySystem``: the conventional RFS, linguistic difference
  equations (2.1) and their crisp form (2.4); Example 2.1.1 as ``example_2_1_1``.
* ``RuleBase``: the switched RFS (5.7) whose single linguistic state x-bar has
  one value per subsystem (mode) of a switched system (5.5). The subsystems are
  singletons (Def. 5.3.3), so the fuzzy state is a weight vector w on the
  simplex (w_p = h^p) and one step of (5.8)/(5.10) is the fuzzy-automaton update
  reconstructed in methods-setpoint.md §4.2 (erratum 22: the left side of (5.8a)
  is the membership of x-bar(k+1) in L_p):

      w_p(k+1) = sum_{j,q} [w(j,q) = p] pbar_{j,q} w_j(k) prod_i mu_{q_i}(u_i)
                 / sum_{j,q} pbar_{j,q} w_j(k) prod_i mu_{q_i}(u_i)

  with rule weights pbar > 0 (5.9), (5.10); with all pbar = 1 the denominator is
  1 by (5.8b).

``check_conditions`` tests a partition against the membership rules of
Defs. 5.3.1 (non-strict conditions) and 5.3.2 (strict conditions).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError

__all__ = [
    "Condition",
    "Partition",
    "RecurrentFuzzySystem",
    "Rule",
    "RuleBase",
    "check_conditions",
    "interpolation_order",
    "example_2_1_1",
]


def _as_batch(v: Array, width: int, name: str) -> Array:
    """(width,) or (N, width) -> (N, width) float array; SpecError on a bad shape."""
    a = np.asarray(v, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width:
        raise SpecError(
            f"{name}: expected shape ({width},) or (N, {width}), got {np.shape(v)}"
        )
    if not np.all(np.isfinite(a)):
        raise SpecError(f"{name}: every value must be finite")
    return a


@dataclass(frozen=True)
class Partition:
    """The linguistic values of one crisp signal: k trapezoids with convex sum (2.3).

    ``cores`` holds 2(k-1) nondecreasing points s_1 <= s_2 <= ... (Fig. 2.2(a)):
    term 1 is 1 up to s_1 and falls to 0 at s_2; term i (1 < i < k) rises on
    [s_{2i-3}, s_{2i-2}], is 1 on [s_{2i-2}, s_{2i-1}] and falls on
    [s_{2i-1}, s_{2i}]; term k rises on [s_{2k-3}, s_{2k-2}] and is 1 after.
    A triangle is a middle term with s_{2i-2} = s_{2i-1} (``triangles``).
    s_{2i-1} = s_{2i} is a crisp (rectangular) edge, Def. 5.3.2
    (``rectangular``). At a crisp edge the point itself belongs to the term
    below it, except at the last edge, where it belongs to the last term: the
    end terms are closed (term 1 holds v <= s_1 for k >= 3, term k holds
    v >= s_{2k-2}), so "v = 0" and "v = v_max" are expressible (Sec. 7.3).
    A middle term with both edges crisp at one point would be a singleton, which
    a partition may not hold (Def. 5.3.1); it is refused.
    """

    name: str
    terms: tuple[str, ...]
    cores: tuple[float, ...]

    def __post_init__(self) -> None:
        if isinstance(self.terms, str):
            raise SpecError(
                f"partition {self.name!r}: terms must be a sequence of term names, "
                f"got the string {self.terms!r} (write ({self.terms!r},) for one term)"
            )
        object.__setattr__(self, "terms", tuple(str(t) for t in self.terms))
        try:
            cores = tuple(float(c) for c in self.cores)
        except (TypeError, ValueError):
            raise SpecError(
                f"partition {self.name!r}: cores must be numbers, got {self.cores!r}"
            ) from None
        object.__setattr__(self, "cores", cores)
        k = len(self.terms)
        if k < 1:
            raise SpecError(f"partition {self.name!r}: terms must not be empty")
        if len(set(self.terms)) != k:
            raise SpecError(
                f"partition {self.name!r}: terms {self.terms} are not distinct"
            )
        if len(self.cores) != 2 * (k - 1):
            raise SpecError(
                f"partition {self.name!r}: {k} terms need 2(k-1) = {2 * (k - 1)} "
                f"core points, got {len(self.cores)}"
            )
        c = self.cores
        if not all(math.isfinite(s) for s in c):
            raise SpecError(f"partition {self.name!r}: core points must be finite")
        for i in range(len(c) - 1):
            if c[i + 1] < c[i]:
                raise SpecError(
                    f"partition {self.name!r}: core points must be nondecreasing, "
                    f"s_{i + 2} = {c[i + 1]} < s_{i + 1} = {c[i]}"
                )
        for i in range(1, k - 1):
            lo_a, lo_b = c[2 * i - 2], c[2 * i - 1]
            hi_a, hi_b = c[2 * i], c[2 * i + 1]
            if lo_a == lo_b == hi_a == hi_b:
                raise SpecError(
                    f"partition {self.name!r}: term {self.terms[i]!r} is a singleton "
                    f"at {lo_a} (both edges crisp at one point); Def. 5.3.1 "
                    "allows no singletons"
                )

    @classmethod
    def trapezoids(
        cls, name: str, terms: Sequence[str], cores: Sequence[float]
    ) -> Partition:
        """Trapezoids from their 2(k-1) core points (Fig. 2.2(a))."""
        return cls(name, tuple(terms), tuple(cores))

    @classmethod
    def triangles(
        cls, name: str, terms: Sequence[str], peaks: Sequence[float]
    ) -> Partition:
        """Triangles (Fig. 2.2(b)): term i peaks at peaks[i]; k increasing peaks."""
        p = [float(v) for v in peaks]
        if len(p) != len(terms):
            raise SpecError(
                f"partition {name!r}: {len(terms)} terms need {len(terms)} peaks, "
                f"got {len(p)}"
            )
        cores: list[float] = []
        for i in range(len(p) - 1):
            cores += [p[i], p[i + 1]]
        return cls(name, tuple(terms), tuple(cores))

    @classmethod
    def rectangular(
        cls, name: str, terms: Sequence[str], edges: Sequence[float]
    ) -> Partition:
        """Rectangular (crisp 0/1) memberships, Def. 5.3.2: k-1 edge points."""
        e = [float(v) for v in edges]
        if len(e) != len(terms) - 1:
            raise SpecError(
                f"partition {name!r}: {len(terms)} terms need {len(terms) - 1} "
                f"edges, got {len(e)}"
            )
        return cls(name, tuple(terms), tuple(v for x in e for v in (x, x)))

    @property
    def k(self) -> int:
        """Number of linguistic values."""
        return len(self.terms)

    def index(self, term: str) -> int:
        """Position of ``term``; SpecError naming the known terms."""
        try:
            return self.terms.index(term)
        except ValueError:
            raise SpecError(
                f"partition {self.name!r}: unknown term {term!r}; "
                f"known terms: {', '.join(self.terms)}"
            ) from None

    def is_crisp(self, edge: int) -> bool:
        """True if edge ``edge`` (terms edge / edge+1, 0-based) is rectangular."""
        return self.cores[2 * edge] == self.cores[2 * edge + 1]

    def _upper(self, v: Array) -> Array:
        """(N,) -> (N, k-1): the share of the terms above each edge, in [0, 1]."""
        k = self.k
        out = np.empty((v.shape[0], k - 1))
        for e in range(k - 1):
            a, b = self.cores[2 * e], self.cores[2 * e + 1]
            if a == b:
                out[:, e] = (v >= a) if e == k - 2 else (v > a)
            else:
                # clip before dividing: no overflow on a nearly crisp edge
                out[:, e] = np.minimum(np.maximum(v - a, 0.0), b - a) / (b - a)
        return out

    def memberships(self, v: Array) -> Array:
        """Memberships (2.3) of crisp values: (N,) -> (N, k), >= 0, rows sum to 1."""
        a = np.asarray(v, dtype=float).reshape(-1)
        if not np.all(np.isfinite(a)):
            raise SpecError(f"partition {self.name!r}: values must be finite")
        if self.k == 1:
            return np.ones((a.shape[0], 1))
        r = self._upper(a)
        mu = np.empty((a.shape[0], self.k))
        mu[:, 0] = 1.0 - r[:, 0]
        mu[:, 1:-1] = r[:, :-1] - r[:, 1:]
        mu[:, -1] = r[:, -1]
        return mu

    def centres(self) -> Array:
        """(k,) a representative crisp value per term: the middle of its core.

        The end terms' cores are unbounded; their representative is the finite
        core end (s_1, s_{2k-2}). For triangles these are the peaks. Used as the
        singleton values s_L of the crisp form (2.4).
        """
        k = self.k
        if k == 1:
            return np.zeros(1)
        c = self.cores
        out = [c[0]]
        out += [(c[2 * i - 1] + c[2 * i]) / 2 for i in range(1, k - 1)]
        out.append(c[-1])
        return np.asarray(out, dtype=float)

    def support(self, term: str) -> tuple[float, float]:
        """The closure of {v : mu_term(v) > 0} as (lo, hi) (+-inf at the ends)."""
        i = self.index(term)
        c = self.cores
        lo = -math.inf if i == 0 else c[2 * i - 2]
        hi = math.inf if i == self.k - 1 else c[2 * i + 1]
        return lo, hi

    def core(self, term: str) -> tuple[float, float]:
        """The closure of {v : mu_term(v) = 1} as (lo, hi) (+-inf at the ends)."""
        i = self.index(term)
        c = self.cores
        lo = -math.inf if i == 0 else c[2 * i - 1]
        hi = math.inf if i == self.k - 1 else c[2 * i]
        return lo, hi


@dataclass(frozen=True)
class Condition:
    """A switching condition on one signal, the input of ``check_conditions``.

    ``term`` may be active (mu > 0) only inside ``allowed`` (Def. 5.3.1 rule 1:
    the interpolation starts only once the condition holds) and must be fully
    active (mu = 1) inside ``forced`` (rule 2: the interpolation is done before a
    strict condition, an invariant, is violated). ``strict`` marks a strict
    condition "xi = c" (Def. 5.3.2): then allowed = forced and the term needs a
    rectangular membership at the interval's finite ends. Intervals are closed;
    use +-inf for an open side.
    """

    term: str
    allowed: tuple[float, float]
    forced: tuple[float, float] | None = None
    strict: bool = False
    label: str = ""


def check_conditions(
    partition: Partition, conditions: Sequence[Condition]
) -> list[str]:
    """Which rule of Defs. 5.3.1 / 5.3.2 ``partition`` violates; [] = all hold.

    Each message names the definition and rule, the term and the offending
    values. Rule 3 of Def. 5.3.1 (an interpolation towards a subsystem ends
    before one away from it starts) is not checked here: a Partition only
    guarantees that within one input the ramps of neighbouring edges never
    overlap and every term reaches 1, but rule 3 is about interpolations
    between modes, i.e. about the rule base and how the inputs move together
    in a run. ``interpolation_order`` checks it on a recorded run.
    """
    out: list[str] = []
    for cond in conditions:
        try:
            lo_s, hi_s = partition.support(cond.term)
            lo_c, hi_c = partition.core(cond.term)
        except SpecError as exc:
            out.append(str(exc))
            continue
        i = partition.index(cond.term)
        a_lo, a_hi = (float(v) for v in cond.allowed)
        what = f"term {cond.term!r} of {partition.name!r}"
        if cond.label:
            what += f" ({cond.label})"
        if lo_s < a_lo or hi_s > a_hi:
            out.append(
                f"Def. 5.3.1 rule 1: {what} is > 0 on [{lo_s}, {hi_s}], outside the "
                f"region [{a_lo}, {a_hi}] where its condition holds (the "
                "interpolation starts before the condition is fulfilled)"
            )
        forced = (
            cond.forced
            if cond.forced is not None
            else (cond.allowed if cond.strict else None)
        )
        if forced is not None:
            f_lo, f_hi = (float(v) for v in forced)
            if f_lo < lo_c or f_hi > hi_c:
                out.append(
                    f"Def. 5.3.1 rule 2: {what} must be 1 on [{f_lo}, {f_hi}] but its "
                    f"core is [{lo_c}, {hi_c}] (the interpolation is not done before "
                    "the strict condition is violated)"
                )
        if cond.strict:
            if cond.forced is not None and tuple(cond.forced) != tuple(cond.allowed):
                out.append(
                    f"Def. 5.3.2: {what} is strict, so allowed {cond.allowed} must "
                    f"equal forced {cond.forced}"
                )
            edges = []
            if i > 0 and math.isfinite(a_lo):
                edges.append(i - 1)
            if i < partition.k - 1 and math.isfinite(a_hi):
                edges.append(i)
            for e in edges:
                if not partition.is_crisp(e):
                    s1, s2 = partition.cores[2 * e], partition.cores[2 * e + 1]
                    out.append(
                        f"Def. 5.3.2: {what} is a strict condition and needs a "
                        f"rectangular membership, but its edge "
                        f"{partition.terms[e]!r}/{partition.terms[e + 1]!r} ramps "
                        f"over [{s1}, {s2}] (set s_{2 * e + 1} = s_{2 * e + 2})"
                    )
    return out


@dataclass(frozen=True)
class Rule:
    """One rule (5.7): if x-bar is ``mode`` and u-bar is ``terms`` then ``then``.

    ``weight`` is the rule weight pbar_C > 0 of (5.9), Remark 5.3.1.
    """

    mode: str
    terms: tuple[str, ...]
    then: str
    weight: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.terms, str):
            raise SpecError(
                f"rule {self.mode!r}: terms must be a sequence of input terms, got "
                f"the string {self.terms!r} (write ({self.terms!r},) for one input)"
            )
        object.__setattr__(self, "terms", tuple(self.terms))
        w = self.weight
        try:
            wf = float(w)
        except (TypeError, ValueError):
            raise SpecError(
                f"rule ({self.mode} with [{', '.join(self.terms)}] -> {self.then}): "
                f"weight {w!r} is not a number "
                "(range: finite and > 0, (5.9))"
            ) from None
        if isinstance(w, bool) or not (math.isfinite(wf) and wf > 0):
            raise SpecError(
                f"rule ({self.mode} with [{', '.join(self.terms)}] -> {self.then}): "
                f"weight {w!r} outside the range finite and > 0 (5.9)"
            )
        object.__setattr__(self, "weight", wf)


@dataclass(frozen=True)
class RuleBase:
    """A switched RFS (5.7)-(5.10): modes (singletons, Def. 5.3.3), inputs, rules.

    Well formed means: one rule per (mode, input-term combination), every
    mode and term known, every weight finite and > 0. ``__post_init__``
    checks it and raises SpecError naming the rule; ``from_rows`` names row
    and cell. Combinations run with the first input slowest (the column order
    of Table 7.2: [Z,S], [Z,L], [S,S], ...).
    """

    modes: tuple[str, ...]
    inputs: tuple[Partition, ...]
    rules: tuple[Rule, ...]
    title: str = ""
    note: str = ""
    _table: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "modes", tuple(self.modes))
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "rules", tuple(self.rules))
        if not self.modes:
            raise SpecError("rule base: modes must not be empty")
        if len(set(self.modes)) != len(self.modes):
            raise SpecError(f"rule base: modes {self.modes} are not distinct")
        for p in self.inputs:
            if not isinstance(p, Partition):
                raise SpecError(f"rule base: inputs must be Partitions, got {p!r}")
        combos = self.combinations()
        c_index = {c: i for i, c in enumerate(combos)}
        m_index = {m: i for i, m in enumerate(self.modes)}
        zeta, nq = len(self.modes), len(combos)
        table = np.zeros((zeta, nq, zeta))
        seen: dict[tuple[str, tuple[str, ...]], int] = {}
        for r, rule in enumerate(self.rules):
            where = f"rule {r + 1} ({_rule_text(rule)})"
            if rule.mode not in m_index:
                raise SpecError(
                    f"{where}: unknown mode {rule.mode!r}; modes: "
                    f"{', '.join(self.modes)}"
                )
            if rule.then not in m_index:
                raise SpecError(
                    f"{where}: unknown conclusion mode {rule.then!r}; modes: "
                    f"{', '.join(self.modes)}"
                )
            if len(rule.terms) != len(self.inputs):
                raise SpecError(
                    f"{where}: {len(rule.terms)} input terms, the rule base has "
                    f"{len(self.inputs)} inputs "
                    f"({', '.join(p.name for p in self.inputs)})"
                )
            for p, t in zip(self.inputs, rule.terms, strict=True):
                if t not in p.terms:
                    raise SpecError(
                        f"{where}: unknown term {t!r} of input {p.name!r}; terms: "
                        f"{', '.join(p.terms)}"
                    )
            w = float(rule.weight)
            if not (math.isfinite(w) and w > 0):
                raise SpecError(
                    f"{where}: weight must be finite and > 0 (5.9), got {w}"
                )
            key = (rule.mode, tuple(rule.terms))
            if key in seen:
                raise SpecError(
                    f"{where}: duplicates rule {seen[key] + 1} "
                    "(same mode and input terms)"
                )
            seen[key] = r
            table[
                m_index[rule.mode], c_index[tuple(rule.terms)], m_index[rule.then]
            ] = w
        missing = [(m, c) for m in self.modes for c in combos if (m, c) not in seen]
        if missing:
            shown = "; ".join(f"{m} with [{', '.join(c)}]" for m, c in missing[:6])
            more = f" and {len(missing) - 6} more" if len(missing) > 6 else ""
            raise SpecError(
                f"rule base: {len(missing)} combination(s) have no rule: {shown}{more}"
            )
        object.__setattr__(self, "_table", table)

    def combinations(self) -> list[tuple[str, ...]]:
        """Every input-term combination, the first input slowest."""
        return list(itertools.product(*(p.terms for p in self.inputs)))

    @property
    def zeta(self) -> int:
        """Number of modes (subsystems)."""
        return len(self.modes)

    def mode_index(self, mode: str) -> int:
        """Position of ``mode``; SpecError naming the modes."""
        try:
            return self.modes.index(mode)
        except ValueError:
            raise SpecError(
                f"rule base: unknown mode {mode!r}; modes: {', '.join(self.modes)}"
            ) from None

    def one_hot(self, mode: str | int, n: int = 1) -> Array:
        """(n, zeta) the weight vector of a single active mode."""
        i = self.mode_index(mode) if isinstance(mode, str) else int(mode)
        w = np.zeros((n, self.zeta))
        w[:, i] = 1.0
        return w

    def input_memberships(self, u: Array) -> Array:
        """(m,)|(N, m) -> (N, Q): product memberships per combination."""
        m = len(self.inputs)
        ub = _as_batch(u, m, "rule base input u")
        prod = np.ones((ub.shape[0], 1))
        for i, p in enumerate(self.inputs):
            mu = p.memberships(ub[:, i])
            prod = (prod[:, :, None] * mu[:, None, :]).reshape(ub.shape[0], -1)
        return prod

    def step(self, w: Array, u: Array) -> Array:
        """One fuzzy-automaton update (5.8)/(5.10): w (zeta,)|(N, zeta), u (m,)|(N, m).

        Returns (N, zeta).

        The result lies on the simplex. With rule weights 1 it is (5.8a); with
        weights pbar it is (5.10), normalised by the weighted sum. A batch of
        one broadcasts against the other argument.
        """
        wb = _as_batch(w, self.zeta, "rule base weights w")
        if np.any(wb < -1e-12):
            raise SpecError(
                "rule base weights w: must be >= 0 (a point of the simplex)"
            )
        mu = self.input_memberships(u)
        if wb.shape[0] != mu.shape[0]:
            if wb.shape[0] == 1:
                wb = np.broadcast_to(wb, (mu.shape[0], self.zeta))
            elif mu.shape[0] == 1:
                mu = np.broadcast_to(mu, (wb.shape[0], mu.shape[1]))
            else:
                raise SpecError(
                    f"rule base: batch sizes differ, w has {wb.shape[0]} rows and u "
                    f"has {mu.shape[0]}"
                )
        num = np.einsum("nj,nq,jqp->np", wb, mu, self._table)
        den = num.sum(axis=1, keepdims=True)
        if np.any(den <= 0):
            raise SpecError("rule base weights w: must not be all zero")
        return num / den

    def flows(self, w: Array, u: Array) -> Array:
        """(N, zeta, zeta): the weight moved from mode j to mode p by one step.

        F[n, j, p] = w_j mu_c(u) pbar_C / den over the rules (j, c) -> p, so
        ``flows(w, u).sum(axis=1)`` is ``step(w, u)``; F[n, j, p] > 0 for j != p
        is an interpolation from j towards p (Def. 5.3.1 rule 3).
        """
        wb = _as_batch(w, self.zeta, "rule base weights w")
        mu = self.input_memberships(u)
        if wb.shape[0] != mu.shape[0]:
            if wb.shape[0] == 1:
                wb = np.broadcast_to(wb, (mu.shape[0], self.zeta))
            elif mu.shape[0] == 1:
                mu = np.broadcast_to(mu, (wb.shape[0], mu.shape[1]))
            else:
                raise SpecError(
                    f"rule base: batch sizes differ, w has {wb.shape[0]} rows and u "
                    f"has {mu.shape[0]}"
                )
        F = np.einsum("nj,nq,jqp->njp", wb, mu, self._table)
        den = F.sum(axis=(1, 2))[:, None, None]
        if np.any(den <= 0):
            raise SpecError("rule base weights w: must not be all zero")
        return F / den

    def conclusion(self, mode: str, terms: Sequence[str]) -> str:
        """The linguistic step (5.7): the conclusion of the rule (mode, terms)."""
        for rule in self.rules:
            if rule.mode == mode and tuple(rule.terms) == tuple(terms):
                return rule.then
        raise SpecError(
            f"rule base: no rule for mode {mode!r} with terms {list(terms)}"
        )

    @classmethod
    def from_rows(
        cls,
        modes: Sequence[str],
        inputs: Sequence[Partition],
        rows: Sequence[Sequence[str]],
        title: str = "",
        note: str = "",
    ) -> RuleBase:
        """A rule base from table rows [mode, term_1, ..., term_m, then, (weight)].

        The weight cell may be omitted (1). Every error names the row (1-based)
        and the cell (its column name and 1-based position).
        """
        modes = tuple(modes)
        inputs = tuple(inputs)
        m = len(inputs)
        heads = ["mode", *(p.name for p in inputs), "then", "weight"]
        rules: list[Rule] = []
        for r, row in enumerate(rows):
            cells = [str(c).strip() for c in row]
            where = f"row {r + 1}"
            if len(cells) not in (m + 2, m + 3):
                raise SpecError(
                    f"{where}: {len(cells)} cells, expected {m + 2} or {m + 3} "
                    f"({', '.join(heads)})"
                )

            def bad(col: int, msg: str, where: str = where) -> SpecError:
                return SpecError(f"{where}, cell {col + 1} ({heads[col]}): {msg}")

            if cells[0] not in modes:
                raise bad(0, f"unknown mode {cells[0]!r}; modes: {', '.join(modes)}")
            for i, p in enumerate(inputs):
                if cells[1 + i] not in p.terms:
                    raise bad(
                        1 + i,
                        f"unknown term {cells[1 + i]!r}; terms of {p.name!r}: "
                        f"{', '.join(p.terms)}",
                    )
            if cells[m + 1] not in modes:
                raise bad(
                    m + 1, f"unknown mode {cells[m + 1]!r}; modes: {', '.join(modes)}"
                )
            weight = 1.0
            if len(cells) == m + 3:
                try:
                    weight = float(cells[m + 2])
                except ValueError:
                    raise bad(m + 2, f"not a number: {cells[m + 2]!r}") from None
                if not (math.isfinite(weight) and weight > 0):
                    raise bad(
                        m + 2, f"weight must be finite and > 0 (5.9), got {weight}"
                    )
            key = (cells[0], tuple(cells[1 : m + 1]))
            for r0, prev in enumerate(rules):
                if (prev.mode, prev.terms) == key:
                    raise SpecError(
                        f"{where}: duplicates row {r0 + 1} (mode {key[0]!r} with "
                        f"[{', '.join(key[1])}])"
                    )
            rules.append(Rule(key[0], key[1], cells[m + 1], weight))
        return cls(modes, inputs, tuple(rules), title=title, note=note)

    @classmethod
    def from_table(
        cls,
        modes: Sequence[str],
        inputs: Sequence[Partition],
        table: Mapping[str, Sequence[str]],
        title: str = "",
        note: str = "",
    ) -> RuleBase:
        """A rule base from a compact table: per active mode, the conclusions in
        combination order (first input slowest), as Table 7.2 prints it."""
        inputs = tuple(inputs)
        combos = list(itertools.product(*(p.terms for p in inputs)))
        rows: list[list[str]] = []
        for mode, thens in table.items():
            if len(thens) != len(combos):
                raise SpecError(
                    f"table row {mode!r}: {len(thens)} conclusions, expected "
                    f"{len(combos)} (one per input combination)"
                )
            rows += [[mode, *c, t] for c, t in zip(combos, thens, strict=True)]
        return cls.from_rows(modes, inputs, rows, title=title, note=note)

    def rows(self) -> list[list[str]]:
        """[mode, term_1, ..., term_m, then, weight] per rule, for a GUI table."""
        return [[r.mode, *r.terms, r.then, f"{float(r.weight):g}"] for r in self.rules]

    def header(self) -> list[str]:
        """Column names matching ``rows``."""
        return ["mode", *(p.name for p in self.inputs), "then", "weight"]


def interpolation_order(
    rule_base: RuleBase,
    w: Array,
    u: Array,
    times: Array | None = None,
    tol: float = 1e-9,
    strict: bool = False,
) -> list[str]:
    """Def. 5.3.1 rule 3 on a run: every sample where it fails; [] = holds.

    Rule 3 ("an interpolation towards a subsystem has to be done before
    interpolating from that subsystem towards another one is allowed") is a
    condition on the *run*: whether the interpolation towards p has ended
    depends on how the inputs move, i.e. on the loop, not on a Partition or
    the rule base alone (a static test would have to know which input
    combinations follow which). It is therefore checked on a recorded run:
    ``w`` (K, zeta) the weights w(k) (row k the result of step k), ``u`` (K, m)
    the RFS inputs u(k) that produced row k from row k - 1.

    Flows are net (F[j, p] - F[p, j]): an exchange between two modes in a fuzzy
    zone is one interpolation, in the direction of its net flow. Two readings:
    default, no mode p gets net weight from some s and gives net weight to
    some q in the same step (an interpolation from p while one towards p
    runs); ``strict``: a net outflow from p is allowed only after w_p has
    reached 1 (within ``tol``) since the last net inflow into p ("done").

    Returns one message per mode with the count of failing samples and the
    first one (t = ``times`` or the sample index).
    """
    W = np.asarray(w, dtype=float)
    U = np.atleast_2d(np.asarray(u, dtype=float))
    if W.ndim != 2 or W.shape[1] != rule_base.zeta:
        raise SpecError(f"w: expected (K, {rule_base.zeta}) weights, got {W.shape}")
    if U.shape[0] != W.shape[0]:
        raise SpecError(
            f"u: expected {W.shape[0]} rows (one per w row), got {U.shape[0]}"
        )
    t = np.arange(W.shape[0], dtype=float) if times is None else np.asarray(times)
    F = rule_base.flows(W[:-1], U[1:])  # step k: w(k-1), u(k) -> w(k)
    z = rule_base.zeta
    N = F - np.transpose(F, (0, 2, 1))  # net flow j -> p (an exchange cancels)
    inflow = (tol < N).any(axis=1)  # (K-1, zeta): some s moves weight to p
    outflow = (tol < N).any(axis=2)  # p moves weight to some q
    if strict:
        bad = np.zeros_like(outflow)
        pending = np.zeros(z, dtype=bool)
        for k in range(F.shape[0]):
            bad[k] = outflow[k] & (pending | inflow[k])
            pending = (pending | inflow[k]) & ~(W[k + 1] >= 1.0 - tol)
    else:
        bad = inflow & outflow
    out: list[str] = []
    for p in range(z):
        ks = np.flatnonzero(bad[:, p])
        if ks.size:
            out.append(
                f"Def. 5.3.1 rule 3: mode {rule_base.modes[p]!r} gives weight away "
                f"while an interpolation towards it "
                f"{'is not done' if strict else 'runs'} at {ks.size} samples, the "
                f"first at t = {float(t[ks[0] + 1]):.6g}"
            )
    return out


def _rule_text(rule: Rule) -> str:
    return f"{rule.mode} with [{', '.join(map(str, rule.terms))}] -> {rule.then}"


@dataclass(frozen=True)
class RecurrentFuzzySystem:
    """A conventional discrete-time RFS (2.1) and its crisp form (2.4).

    ``rules`` maps (state terms j, input terms q) to the conclusion state terms
    w(j, q), one term per state component; every combination must be present.
    The crisp form defuzzifies with the conclusion terms' core positions s_L
    (``Partition.centres``, the peaks for triangles):

        x(k+1) = sum_{j,q} s_{w(j,q)} prod_i mu_{j_i}(x_i) prod_p mu_{q_p}(u_p)   (2.4)
    """

    states: tuple[Partition, ...]
    inputs: tuple[Partition, ...]
    rules: Mapping[tuple[tuple[str, ...], tuple[str, ...]], tuple[str, ...]]
    title: str = ""
    note: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "states", tuple(self.states))
        object.__setattr__(self, "inputs", tuple(self.inputs))
        n = len(self.states)
        for (j, q), w in self.rules.items():
            where = f"rule [{', '.join(j)}] / [{', '.join(q)}] -> [{', '.join(w)}]"
            if len(j) != n or len(w) != n or len(q) != len(self.inputs):
                raise SpecError(
                    f"{where}: needs {n} state terms, {len(self.inputs)} input terms "
                    f"and {n} conclusion terms"
                )
            for p, t in zip(self.states, (*j,), strict=True):
                if t not in p.terms:
                    raise SpecError(f"{where}: unknown term {t!r} of state {p.name!r}")
            for p, t in zip(self.states, (*w,), strict=True):
                if t not in p.terms:
                    raise SpecError(f"{where}: unknown term {t!r} of state {p.name!r}")
            for p, t in zip(self.inputs, (*q,), strict=True):
                if t not in p.terms:
                    raise SpecError(f"{where}: unknown term {t!r} of input {p.name!r}")
        for j in itertools.product(*(p.terms for p in self.states)):
            for q in itertools.product(*(p.terms for p in self.inputs)):
                if (j, q) not in self.rules:
                    raise SpecError(
                        f"RFS: no rule for x = [{', '.join(j)}], u = [{', '.join(q)}]"
                    )

    def next_terms(self, j: Sequence[str], q: Sequence[str]) -> tuple[str, ...]:
        """The linguistic difference equation (2.1): the conclusion w(j, q)."""
        key = (tuple(j), tuple(q))
        if key not in self.rules:
            raise SpecError(f"RFS: no rule for x = {list(j)}, u = {list(q)}")
        return tuple(self.rules[key])

    def step(self, x: Array, u: Array) -> Array:
        """The crisp form (2.4): (n,)|(N, n), (m,)|(N, m) -> (N, n)."""
        n, m = len(self.states), len(self.inputs)
        xb = _as_batch(x, n, "RFS state x")
        ub = _as_batch(u, m, "RFS input u")
        if xb.shape[0] != ub.shape[0]:
            if xb.shape[0] == 1:
                xb = np.broadcast_to(xb, (ub.shape[0], n))
            elif ub.shape[0] == 1:
                ub = np.broadcast_to(ub, (xb.shape[0], m))
            else:
                raise SpecError("RFS: batch sizes of x and u differ")
        mu_x = [p.memberships(xb[:, i]) for i, p in enumerate(self.states)]
        mu_u = [p.memberships(ub[:, i]) for i, p in enumerate(self.inputs)]
        cents = [p.centres() for p in self.states]
        out = np.zeros((xb.shape[0], n))
        for (j, q), w in self.rules.items():
            g = np.ones(xb.shape[0])
            for i, p in enumerate(self.states):
                g = g * mu_x[i][:, p.index(j[i])]
            for i, p in enumerate(self.inputs):
                g = g * mu_u[i][:, p.index(q[i])]
            s = np.array([cents[i][p.index(w[i])] for i, p in enumerate(self.states)])
            out += g[:, None] * s[None, :]
        return out


def example_2_1_1() -> RecurrentFuzzySystem:
    """Example 2.1.1: two states {small, large}, one input {off, on}; rule (2.2).

    The thesis gives rule (2.2) only ("x = [small, large], u = on -> x(k+1) =
    [large, small]") and no numbers; the rest of the rule base and the cores
    are authored (a reconstruction): "on" toggles every component, "off" holds
    the state. Cores: small at 0, large at 1 (triangles); the input is crisp,
    off for u < 0.5 and on for u >= 0.5 (OCR: the thesis prints "L_1^u = on,
    L_1^u = off"; the second is L_2^u).
    """
    size = ("small", "large")
    xs = tuple(Partition.triangles(f"x{i + 1}", size, (0.0, 1.0)) for i in range(2))
    u = Partition.rectangular("u", ("off", "on"), (0.5,))
    flip = {"small": "large", "large": "small"}
    rules: dict[tuple[tuple[str, ...], tuple[str, ...]], tuple[str, ...]] = {}
    for j in itertools.product(size, size):
        rules[(j, ("on",))] = tuple(flip[t] for t in j)
        rules[(j, ("off",))] = j
    return RecurrentFuzzySystem(
        xs,
        (u,),
        rules,
        title="Example 2.1.1",
        note="rule (2.2) from the thesis; the other seven rules and the cores are "
        "authored (a reconstruction)",
    )
