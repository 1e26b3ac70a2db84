"""Shared fixtures: no internet, the optional ../shared samples, the torch device."""

from __future__ import annotations

import ipaddress
import os
import pathlib
import socket
from collections.abc import Iterator
from typing import Any

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED = pathlib.Path(os.environ.get("SEDIFT_SHARED", ROOT.parent / "shared"))


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--device", default="cpu", help="torch device for model tests (cpu, cuda)")


def _is_loopback(address: Any) -> bool:
    if isinstance(address, tuple) and address:
        host = address[0]
        if host in ("localhost",):
            return True
        try:
            return ipaddress.ip_address(host).is_loopback
        except ValueError:
            return False
    return True  # AF_UNIX and friends


@pytest.fixture(autouse=True)
def _no_internet(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Make every non-loopback connection fail: no test may touch the internet."""
    real_connect = socket.socket.connect
    real_connect_ex = socket.socket.connect_ex

    def guarded_connect(self: socket.socket, address: Any) -> Any:
        if not _is_loopback(address):
            raise ConnectionRefusedError(f"tests may not connect to {address!r} (loopback only)")
        return real_connect(self, address)

    def guarded_connect_ex(self: socket.socket, address: Any) -> Any:
        if not _is_loopback(address):
            raise ConnectionRefusedError(f"tests may not connect to {address!r} (loopback only)")
        return real_connect_ex(self, address)

    monkeypatch.setattr(socket.socket, "connect", guarded_connect)
    monkeypatch.setattr(socket.socket, "connect_ex", guarded_connect_ex)
    yield


@pytest.fixture(scope="session")
def shared_samples() -> pathlib.Path:
    """``../shared/samples``; tests that use it skip when it is absent (a plain clone)."""
    path = SHARED / "samples"
    if not path.is_dir():
        pytest.skip(f"{path} not present (the shared samples sit beside a developer checkout)")
    return path


@pytest.fixture(scope="session")
def device(request: pytest.FixtureRequest) -> str:
    """The torch device for model tests: CPU unless ``--device=cuda`` is given and available."""
    name = str(request.config.getoption("--device"))
    if name.startswith("cuda"):
        torch = pytest.importorskip("torch")
        if not torch.cuda.is_available():
            pytest.skip("CUDA requested but not available")
    return name


@pytest.fixture
def one_torch_thread() -> Iterator[None]:
    """Run torch on one thread: on a shared 2-core machine OpenMP oversubscription is 10x slower."""
    torch = pytest.importorskip("torch")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
