"""Model tests run torch on one thread (see ``one_torch_thread`` in tests/conftest.py)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest


@pytest.fixture(autouse=True)
def _model_tests_use_one_torch_thread(one_torch_thread: None) -> Iterator[None]:
    yield
