"""The module boundaries of style.md section 2, checked on the source."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).parents[1]
FORBIDDEN = {
    "sedift_data": {"torch", "click", "sedift_model", "sedift_cli"},
    "sedift_model": {"h5py", "tables", "click", "sedift_cli"},
}


def _imported_names(path: pathlib.Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            out.append((node.lineno, node.module or ""))
    return out


@pytest.mark.parametrize("pkg", sorted(FORBIDDEN))
def test_imports_respect_boundaries(pkg: str) -> None:
    files = list((ROOT / pkg).rglob("*.py"))
    assert files, f"no sources under {pkg}"
    for path in files:
        for lineno, name in _imported_names(path):
            assert name.split(".")[0] not in FORBIDDEN[pkg], f"{path}:{lineno}: imports {name}"
            if pkg != "sedift_data":
                assert not name.startswith("sedift_data._"), f"{path}:{lineno}: private {name}"


def test_model_reads_no_hdf5_directly() -> None:
    for path in (ROOT / "sedift_model").rglob("*.py"):
        text = path.read_text()
        for token in ("h5py", "read_hdf", "HDFStore"):
            assert token not in text, f"{path}: mentions {token}; read shards via sedift_data"


def test_boundary_check_catches_a_violation(tmp_path: pathlib.Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("import torch\nfrom click import echo\n")
    names = [n for _, n in _imported_names(bad)]
    assert "torch" in names and "click" in names


@pytest.mark.parametrize("module", ["sedift_data", "sedift_cli.data", "sedift_cli.model"])
def test_import_leaves_torch_out(module: str) -> None:
    code = f"import sys, {module}; sys.exit(1 if 'torch' in sys.modules else 0)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, f"importing {module} imported torch: {result.stderr}"
