"""Small helpers shared by the tests."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_for(pred: Callable[[], bool], timeout: float = 60.0) -> None:
    """Poll ``pred`` until true; TimeoutError after ``timeout`` seconds."""
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError("condition not reached")
        time.sleep(0.02)


def random_vertex_spec(
    r: int,
    n: int = 8,
    m: int = 3,
    seed: int = 0,
    spread: float = 0.1,
    actuator: bool = True,
    **fields: object,
):  # noqa: ANN201 - a DesignSpec (imported lazily: helpers stay light)
    """A random T-S vertex system with a common B, |x_i| <= 1, for LMI tests/benches.

    Vertices A0 + spread N(0, 1) around an A0 shifted to spectral abscissa 0.5
    (open-loop unstable), one B for all; the actuator (tau 50, rate 10) if
    ``actuator``. ``fields`` go to the DesignSpec (e.g. mc_runs, samples).
    """
    import numpy as np

    from tsstudio.synthesis.design import DesignSpec

    rng = np.random.default_rng(seed)
    A0 = rng.normal(size=(n, n))
    A0 -= (np.linalg.eigvals(A0).real.max() - 0.5) * np.eye(n)
    A = np.stack([A0 + spread * rng.normal(size=(n, n)) for _ in range(r)])
    B = np.repeat(rng.normal(size=(1, n, m)), r, axis=0)
    names = tuple(f"x{i + 1}" for i in range(n))
    return DesignSpec(
        plant="ts-vertices",
        uod={},
        u_max=np.ones(m),
        alpha=0.1,
        udot_max=np.full(m, 10.0) if actuator else None,
        tau=np.full(m, 50.0) if actuator else None,
        vertices_A=A,
        vertices_B=B,
        state_names=names,
        x_max={s: 1.0 for s in names},
        **fields,
    )


def vertices_project(
    path, r: int, n: int, m: int, seed: int, spread: float, actuator: bool
) -> str:  # noqa: ANN001
    """``random_vertex_spec``'s system written as a ts-vertices project JSON file."""
    import json

    spec = random_vertex_spec(r, n, m, seed, spread, actuator)
    design: dict = {"u_max": [1.0] * m, "alpha": 0.1, "x_max": dict(spec.x_max)}
    if actuator:
        design |= {"udot_max": [10.0] * m, "tau": [50.0] * m}
    path.write_text(
        json.dumps(
            {
                "plant": {
                    "type": "ts-vertices",
                    "A": spec.vertices_A.tolist(),
                    "B": spec.vertices_B.tolist(),
                },
                "design": design,
            }
        )
    )
    return str(path)


def ex223_actuator_spec(alpha: float, x1: float):  # noqa: ANN201 - a DesignSpec
    """System (3.22): Ex. 2.2.3 with the actuator, u_max 7, u_dot_max 50, tau 50.

    The co-design on |x1| <= ``x1`` at decay rate ``alpha`` (the levels of the
    switching and bridge tests).
    """
    import numpy as np

    from tsstudio.synthesis.design import DesignSpec

    return DesignSpec(
        plant="textbook/ex-2.2.3",
        uod={"x1": x1},
        u_max=np.array([7.0]),
        udot_max=np.array([50.0]),
        tau=np.array([50.0]),
        gains="co-design",
        alpha=alpha,
        uod_in_lmi=True,
    )
