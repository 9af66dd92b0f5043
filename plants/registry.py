"""Plant registry: names to constructors."""

from __future__ import annotations

from collections.abc import Callable

from tsstudio.plants import pendulum, textbook
from tsstudio.plants.base import Plant

__all__ = ["get_plant", "plant_names"]

_PLANTS: dict[str, Callable[[], Plant]] = {
    "pendulum": pendulum.make_plant,
    "textbook/ex-2.1.2": textbook.ex_2_1_2,
    "textbook/ex-2.2.3": textbook.ex_2_2_3,
    "textbook/ex-9.2.1": textbook.ex_9_2_1,
}


def plant_names() -> list[str]:
    return sorted(_PLANTS)


def get_plant(name: str) -> Plant:
    """Return the plant registered as ``name``; raises KeyError naming the choices."""
    try:
        return _PLANTS[name]()
    except KeyError:
        raise KeyError(
            f"unknown plant {name!r}; known plants: {', '.join(plant_names())}"
        ) from None
