"""The Plant contract: quasi-LPV form, nonlinearities and vector field (Sec. 2.1)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tsstudio.arrays import Array

__all__ = ["NUMPY_OPS", "Form", "Nonlinearity", "NumpyOps", "Param", "Plant"]


class NumpyOps:
    """The numpy side of the ops namespace a ``Nonlinearity.form`` is written against.

    A form is ``form(z, ops)`` with ``z`` a tuple of premise values and ``ops``
    this namespace (elementwise on arrays) or its interval twin
    ``tsstudio.model.bounds.IntervalOps`` (enclosures over boxes, (2.10)). A
    form uses only ``+ - * /``, unary minus, float constants and these
    functions: no comparisons, no branches, so one expression serves both.
    """

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    tan = staticmethod(np.tan)
    exp = staticmethod(np.exp)
    log = staticmethod(np.log)
    sqrt = staticmethod(np.sqrt)
    tanh = staticmethod(np.tanh)
    atan = staticmethod(np.arctan)
    abs = staticmethod(np.abs)
    sqr = staticmethod(np.square)

    @staticmethod
    def pow(x: Any, n: float) -> Any:
        """x**n (integer n for any x, real n for x > 0)."""
        return np.power(x, n)

    @staticmethod
    def sinc(x: Any) -> Any:
        """sin(x)/x, 1 at x = 0 (unnormalised, unlike ``np.sinc``)."""
        return np.sinc(np.asarray(x) / np.pi)


NUMPY_OPS = NumpyOps()
"""The ops namespace of the fast numpy path."""

Form = Callable[[tuple[Any, ...], Any], Any]
"""``form(z, ops) -> theta``: a nonlinearity written once against an ops namespace."""



@dataclass(frozen=True, slots=True)
class Param:
    """A physical parameter with its unit and thesis source."""

    value: float
    unit: str
    source: str


@dataclass(frozen=True, slots=True)
class Nonlinearity:
    """A scalar nonlinearity theta_k(z) of the quasi-LPV form (2.6).

    ``fn`` takes the premise values it depends on, shape (N, len(premises)),
    and returns shape (N,): the fast numpy path. ``form``, when given, is the
    same theta_k written against an ops namespace (``NumpyOps``): evaluated with
    interval ops it encloses theta_k over a box, which proves the sector bounds
    (2.10) (``tsstudio.model.bounds``). A nonlinearity without a form (numpy
    code only) gets sampled bounds, flagged as not proven.
    Build both from one expression with ``Nonlinearity.from_form``.
    """

    name: str
    premises: tuple[str, ...]
    fn: Callable[[Array], Array]
    expression: str = ""
    form: Form | None = None

    @classmethod
    def from_form(
        cls, name: str, premises: tuple[str, ...], form: Form, expression: str = ""
    ) -> Nonlinearity:
        """A nonlinearity whose ``fn`` is ``form`` evaluated with ``NUMPY_OPS``.

        Parameters
        ----------
        name : str
        premises : tuple of str
        form : callable
            ``form(z, ops)`` with ``z`` the tuple of premise columns, in
            ``premises`` order (see ``NumpyOps`` for what a form may use).
        expression : str
            Human-readable formula.
        """

        def fn(z: Array) -> Array:
            z = np.asarray(z, dtype=float)
            if z.ndim != 2:
                z = np.atleast_2d(z)
            cols = tuple(z[:, k] for k in range(z.shape[1]))
            out = np.asarray(form(cols, NUMPY_OPS), dtype=float)
            if out.shape == (z.shape[0],):  # the common case: no broadcast needed
                return out
            return np.broadcast_to(out, (z.shape[0],))

        return cls(name, premises, fn, expression, form)


@dataclass(frozen=True, slots=True)
class Plant:
    """A nonlinear plant ``x' = A(theta) x + B(theta) u`` (2.6).

    Attributes
    ----------
    name : str
        Registry name, e.g. ``"pendulum"``.
    state_names, state_units : tuple of str, length n
        In the thesis's state order.
    input_names, input_units : tuple of str, length m
    premise_names : tuple of str
        Premise variables z_s. A premise that is a state name is read from x;
        others are exogenous (e.g. a reference trajectory, Ex. 9.2.1).
    nonlinearities : tuple of Nonlinearity, length p
    A_of : callable, theta (N, p) -> (N, n, n)
    B_of : callable, theta (N, p) -> (N, n, m)
    f : callable or None, x (N, n), u (N, m) -> (N, n)
        The explicit nonlinear vector field. ``None`` means the quasi-LPV form
        is the model (then ``vector_field`` uses it).
    params : mapping of name -> Param
    vertex_order : "max-first" or "min-first"
        Order of the SE-NL vertices (2.12); Ex. 2.2.3 uses min-first.
    equilibrium_basis : (n, l) array or None
        N with x* = N z for all equilibria (Thm 6.4.1), None if unknown.
    """

    name: str
    title: str
    source: str
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    premise_names: tuple[str, ...]
    nonlinearities: tuple[Nonlinearity, ...]
    A_of: Callable[[Array], Array]
    B_of: Callable[[Array], Array]
    f: Callable[[Array, Array], Array] | None = None
    params: Mapping[str, Param] = field(default_factory=dict)
    vertex_order: str = "max-first"
    equilibrium_basis: Array | None = None
    _theta_cols: tuple[tuple[Callable[[Array], Array], slice | list[int]], ...] = (
        field(init=False, repr=False, compare=False, default=())
    )
    """Per nonlinearity (fn, its premise columns): ``theta``'s hot path."""

    def __post_init__(self) -> None:
        if len(self.state_units) != len(self.state_names):
            raise ValueError("state_units must match state_names in length")
        if len(self.input_units) != len(self.input_names):
            raise ValueError("input_units must match input_names in length")
        if self.vertex_order not in ("max-first", "min-first"):
            raise ValueError("vertex_order must be 'max-first' or 'min-first'")
        for nl in self.nonlinearities:
            unknown = set(nl.premises) - set(self.premise_names)
            if unknown:
                raise ValueError(
                    f"nonlinearity {nl.name} uses unknown premises {unknown}"
                )
        plan = []
        for nl in self.nonlinearities:
            sel = [self.premise_names.index(p) for p in nl.premises]
            run = bool(sel) and sel == list(range(sel[0], sel[0] + len(sel)))
            plan.append((nl.fn, slice(sel[0], sel[0] + len(sel)) if run else sel))
        object.__setattr__(self, "_theta_cols", tuple(plan))

    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def m(self) -> int:
        return len(self.input_names)

    @property
    def premise_state_index(self) -> tuple[int | None, ...]:
        """Index into x of each premise, None for exogenous premises."""
        return tuple(
            self.state_names.index(z) if z in self.state_names else None
            for z in self.premise_names
        )

    @property
    def has_state_premises_only(self) -> bool:
        return all(i is not None for i in self.premise_state_index)

    def premises_of(self, x: Array) -> Array:
        """Premise values z_s of states x (N, n) -> (N, q)."""
        idx = self.premise_state_index
        if any(i is None for i in idx):
            raise ValueError(f"plant {self.name} has exogenous premises")
        return np.asarray(x)[..., list(idx)]

    def theta(self, z: Array) -> Array:
        """Nonlinearities at premise values z (N, q) -> (N, p)."""
        z = np.asarray(z)
        if z.ndim != 2:
            z = np.atleast_2d(z)
        # (p, N) written row by row, returned as its (N, p) transpose (Fortran
        # order): each column contiguous, so that ops broadcasting a (p,) row
        # over it run ~3x faster than over a C-order (N, p) array
        out = np.empty((len(self._theta_cols), z.shape[0]))
        for k, (fn, cols) in enumerate(self._theta_cols):
            out[k] = fn(z[:, cols])  # broadcasts a constant theta_k
        return out.T

    def vector_field(self, x: Array, u: Array) -> Array:
        """Nonlinear dynamics x' = f(x, u), batched over the leading axis."""
        x = np.atleast_2d(x)
        u = np.atleast_2d(u)
        if self.f is not None:
            return self.f(x, u)
        th = self.theta(self.premises_of(x))
        return np.einsum("nij,nj->ni", self.A_of(th), x) + np.einsum(
            "nij,nj->ni", self.B_of(th), u
        )
