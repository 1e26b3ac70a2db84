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

# An xdist worker (`make test`: one per CPU) is one of as many busy processes as there are
# cores, so its numerical libraries get one thread each: OpenBLAS/OpenMP (numpy, scipy, torch)
# and OpenCV. Their spare threads only spin while waiting for a core the other worker holds.
# Set here, before any test module imports numpy, cv2 or torch; the build's and Dask's worker
# processes inherit it; a value set by the caller wins. Tests that want more threads set them.
if os.environ.get("PYTEST_XDIST_WORKER"):
    for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")
    os.environ.setdefault("OPENCV_FOR_THREADS_NUM", "1")


# The costliest test files, with the seconds their tests took together in one xdist worker
# (`--durations=0` of `make test` on 2 workers, December 2026, summed per file; the machine was
# shared). `make test` runs files whole on the workers (--dist loadfile) in collection order
# (--no-loadscope-reorder), and pytest_collection_modifyitems below puts these first, longest
# first: the run does not end waiting on one long file started last. An entry that is stale
# (a file renamed or faster) changes only that order, never what runs.
COSTLY_FILES_S = {
    "tests/data/test_calibration_heated.py": 92,
    "tests/data/test_build_scale.py": 66,
    "tests/data/test_calibration_synth.py": 34,
    "tests/cli/test_train_cmd.py": 32,
    "tests/data/test_build.py": 23,
    "tests/data/test_calibration_pipeline.py": 19,
    "tests/data/test_build_resume.py": 16,
    "tests/data/test_calibration_real.py": 12,
    "tests/model/test_train.py": 10,
    "tests/data/test_aligned_import.py": 9,
    "tests/data/test_aligned_samples.py": 7,
    "tests/data/test_calibration_uav47.py": 6,
    "tests/data/test_synth_session.py": 6,
}


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--device", default="cpu", help="torch device for model tests (cpu, cuda)")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The files of :data:`COSTLY_FILES_S` first, longest first; the rest keep their order."""
    root = pathlib.Path(str(config.rootpath))

    def cost_s(item: pytest.Item) -> float:
        try:
            rel = item.path.resolve().relative_to(root).as_posix()
        except ValueError:
            return 0.0
        return float(COSTLY_FILES_S.get(rel, 0))

    items.sort(key=lambda item: -cost_s(item))  # stable: a file's tests stay in order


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
