"""Model tests run torch on one thread (see ``one_torch_thread`` in tests/conftest.py)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest


@pytest.fixture(autouse=True)
def _model_tests_use_one_torch_thread(one_torch_thread: None) -> Iterator[None]:
    yield


@pytest.fixture(scope="session")
def bench_paper() -> Any:
    """``benchmarks/bench_paper.py`` loaded as a module (its dataset writers serve slow tests)."""
    import importlib.util
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[2] / "benchmarks" / "bench_paper.py"
    spec = importlib.util.spec_from_file_location("bench_paper", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
