"""Shared fixtures: compiled libraries in both precisions, the kernels, the paper preset."""
from __future__ import annotations

import numpy as np
import pytest

from vsa2gen import compiled, derive, params


@pytest.fixture(scope="session")
def lib64() -> compiled.Library:
    return compiled.load("f64")


@pytest.fixture(scope="session")
def lib32() -> compiled.Library:
    return compiled.load("f32")


@pytest.fixture(scope="session", params=["f64", "f32"])
def lib(request: pytest.FixtureRequest) -> compiled.Library:
    return compiled.load(request.param)


@pytest.fixture(scope="session")
def kernels() -> dict:
    return {k.name: k.function for k in derive.kernels()}


@pytest.fixture(scope="session")
def paper() -> params.Params:
    return params.PAPER


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20091011)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: takes several seconds (builds, installs); deselect with -m 'not slow'")
