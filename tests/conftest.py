"""Shared fixtures: plants and presets as the tests use them."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from tsstudio.plants.pendulum import make_plant
from tsstudio.plants.textbook import ex_2_1_2, ex_2_2_3
from tsstudio.presets import get_preset

warnings.filterwarnings("ignore", module="cvxpy")


@pytest.fixture
def pendulum():
    return make_plant()


@pytest.fixture
def textbook_212():
    return ex_2_1_2()


@pytest.fixture
def textbook_223():
    return ex_2_2_3()


@pytest.fixture
def exp1_spec():
    return get_preset("pendulum/exp-1").spec


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
