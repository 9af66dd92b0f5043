"""Plant models in the thesis's state order, SI units (docs/decisions.md §1)."""

from tsstudio.plants.base import Nonlinearity as Nonlinearity
from tsstudio.plants.base import Param as Param
from tsstudio.plants.base import Plant as Plant
from tsstudio.plants.registry import get_plant as get_plant
from tsstudio.plants.registry import plant_names as plant_names

__all__ = ["Nonlinearity", "Param", "Plant", "get_plant", "plant_names"]
