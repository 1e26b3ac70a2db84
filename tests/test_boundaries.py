"""The module boundaries of style.md section 2 and issue 13, checked on the source.

* ``sedift_data`` never imports torch, click, ``sedift_model`` or the CLI; ``sedift_model`` never
  reads HDF5 itself.
* No import circle among the first-party modules: the strongly connected components of the
  graph of *every* import (function-level and ``TYPE_CHECKING`` ones included) are single
  modules. Only ``cli/`` imports lazily (for a fast ``--help``); it is left out of the graph.
* Formats know nothing of the pipeline: ``sedift_data.flir`` and ``sedift_data.weather`` import
  neither captures nor the dataset assembly.
* The CLI uses ``sedift_data`` only through its face, the package itself: ``from sedift_data
  import X`` (or ``sedift_data.X``) with X in ``sedift_data.__all__``, never a submodule,
  public or private (``sedift_data.capture``, ``sedift_data.x._y``). ``sedift_model`` may also
  import the kernel modules (errors, atomic, serde, progress) by the names in their
  ``__all__`` (see ``DATA_FACES``).
"""

from __future__ import annotations

import ast
import importlib
import pathlib
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

ROOT = pathlib.Path(__file__).parents[1]
PACKAGES = {"sedift_data": ROOT / "sedift_data", "sedift_model": ROOT / "sedift_model",
            "sedift_cli": ROOT / "cli"}
FORBIDDEN = {
    "sedift_data": {"torch", "click", "sedift_model", "sedift_cli"},
    "sedift_model": {"h5py", "tables", "click", "sedift_cli"},
}
# circles another change removes (issue 13, calibration/solutions.py and calibration/result.py);
# delete an entry once that change is merged (an entry that no longer occurs is harmless)
PENDING_CYCLES: list[list[str]] = []  # circles allowed by name while a change lands: none now
# a format or a service must not reach up into the pipeline (module prefixes)
LOWER_LAYERS = {
    "sedift_data.flir": ("sedift_data.capture", "sedift_data._capture_type",
                         "sedift_data._paired", "sedift_data.assemble"),
    "sedift_data.weather": ("sedift_data.capture", "sedift_data._capture_type",
                            "sedift_data._paired", "sedift_data.assemble"),
}


@dataclass(frozen=True)
class Import:
    path: pathlib.Path
    lineno: int
    module: str  # the module imported from (absolute)
    names: tuple[str, ...]  # names imported from it (empty for ``import x``)


def _module_name(path: pathlib.Path) -> str:
    for pkg, folder in PACKAGES.items():
        if path.is_relative_to(folder):
            parts = [pkg, *path.relative_to(folder).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts.pop()
            return ".".join(parts)
    raise ValueError(path)


def _imports(path: pathlib.Path, module: str | None = None) -> Iterator[Import]:
    """Every import statement of a file, anywhere in it (relative ones made absolute).

    ``module`` is the file's module name (default: from its place in the source tree).
    """
    here = (module or _module_name(path)).split(".")
    is_package = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(path, node.lineno, alias.name, ())
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                base = here if is_package else here[:-1]
                base = base[: len(base) - node.level + 1]
                module = ".".join([*base, module] if module else base)
            yield Import(path, node.lineno, module, tuple(a.name for a in node.names))


def _sources(pkg: str) -> list[pathlib.Path]:
    files = sorted(PACKAGES[pkg].rglob("*.py"))
    assert files, f"no sources under {pkg}"
    return files


def _first_party_modules() -> set[str]:
    return {_module_name(p) for pkg in PACKAGES for p in _sources(pkg)}


def _graph(pkgs: tuple[str, ...]) -> dict[str, set[str]]:
    """module -> first-party modules it imports (``from pkg import sub`` counts ``pkg.sub`` only,
    as the usual import-graph tools do; ``from pkg import name`` counts ``pkg``)."""
    known = _first_party_modules()
    graph: dict[str, set[str]] = {}
    for pkg in pkgs:
        for path in _sources(pkg):
            edges = graph.setdefault(_module_name(path), set())
            for imp in _imports(path):
                subs = {f"{imp.module}.{n}" for n in imp.names} & known
                if subs:  # ``from pkg import sub``: an arrow to the submodule
                    edges |= subs
                if imp.module in known and (not imp.names or len(subs) < len(imp.names)):
                    edges.add(imp.module)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (or a module importing itself)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan; the graph is a few hundred nodes
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.get(v, ()):
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


@pytest.mark.parametrize("pkg", sorted(FORBIDDEN))
def test_imports_respect_boundaries(pkg: str) -> None:
    for path in _sources(pkg):
        for imp in _imports(path):
            top = imp.module.split(".")[0]
            assert top not in FORBIDDEN[pkg], f"{path}:{imp.lineno}: imports {imp.module}"


def test_no_import_cycle_among_first_party_modules() -> None:
    cycles = [c for c in _cycles(_graph(("sedift_data", "sedift_model")))
              if c not in PENDING_CYCLES]
    assert not cycles, f"import circles: {cycles}"


@pytest.mark.parametrize("lower", sorted(LOWER_LAYERS))
def test_formats_and_services_do_not_import_the_pipeline(lower: str) -> None:
    folder = ROOT / pathlib.Path(*lower.split("."))
    for path in sorted(folder.rglob("*.py")):
        for imp in _imports(path):
            targets = [imp.module, *(f"{imp.module}.{n}" for n in imp.names)]
            for target in targets:
                for banned in LOWER_LAYERS[lower]:
                    assert not (target == banned or target.startswith(banned + ".")), (
                        f"{path}:{imp.lineno}: {lower} imports {target}"
                    )


# the FLIR codec is a format: beside itself it may use only these leaf modules
FLIR_MAY_IMPORT = ("sedift_data.errors", "sedift_data.metadata", "sedift_data.radiometry",
                   "sedift_data.atomic", "sedift_data.flir")


def test_the_flir_codec_imports_only_leaf_modules() -> None:
    for path in sorted((ROOT / "sedift_data" / "flir").rglob("*.py")):
        for imp in _imports(path):
            if imp.module.split(".")[0] != "sedift_data":
                continue
            assert any(imp.module == m or imp.module.startswith(m + ".")
                       for m in FLIR_MAY_IMPORT), f"{path}:{imp.lineno}: flir imports {imp.module}"


# What each package may import of sedift_data. The face is the package itself (its __all__,
# defined by sedift_data/__init__.pyi). sedift_model, a library built on sedift_data, may also
# use the kernel: the leaf modules of typed errors, atomic writes, (de)serialisation and the
# progress rule, imported directly so that no lazy lookup stands between two libraries. The
# CLI is a client of the face alone.
FACE = "sedift_data"
KERNEL = ("sedift_data.errors", "sedift_data.atomic", "sedift_data.serde", "sedift_data.progress")
DATA_FACES = {"sedift_cli": (FACE,), "sedift_model": (FACE, *KERNEL)}


def _public_names(module: str) -> set[str]:
    """A sedift_data module's ``__all__`` (importing these is cheap and imports no torch)."""
    return set(importlib.import_module(module).__all__)


def _data_face_problems(path: pathlib.Path, module: str | None = None,
                        allowed: tuple[str, ...] = (FACE,)) -> Iterator[str]:
    """Where a file uses sedift_data other than through the ``allowed`` modules.

    Allowed: ``from M import X`` with M in ``allowed`` and X in M's ``__all__``, and
    ``import sedift_data`` then ``sedift_data.X`` with X in ``sedift_data.__all__``. Any other
    module of sedift_data (``sedift_data.capture``, ``sedift_data.shards._schema``, ...) is a
    problem, public or private, and so is a name that the module does not list.
    """
    face = _public_names(FACE)
    how = "import it from sedift_data (a name it lacks goes into sedift_data/__init__.pyi)"
    for imp in _imports(path, module):
        where = f"{path}:{imp.lineno}"
        if imp.module != FACE and not imp.module.startswith(FACE + "."):
            continue
        if imp.module not in allowed or (imp.module != FACE and not imp.names):
            yield f"{where}: imports the submodule {imp.module}; {how}"
            continue
        public = _public_names(imp.module)
        for name in imp.names:
            if name not in public:
                yield f"{where}: {imp.module}.{name} is not in {imp.module}.__all__; {how}"
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id == FACE and node.attr not in face):
            yield (f"{path}:{node.lineno}: sedift_data.{node.attr} is not in "
                   f"sedift_data.__all__; {how}")


@pytest.mark.parametrize("pkg", sorted(DATA_FACES))
def test_model_and_cli_use_only_the_face_of_sedift_data(pkg: str) -> None:
    allowed = DATA_FACES[pkg]
    problems = [p for path in _sources(pkg) for p in _data_face_problems(path, None, allowed)]
    assert not problems, "\n".join(problems)


def test_the_face_stub_and_the_package_agree() -> None:
    """Every name of ``__init__.pyi`` is in ``sedift_data.__all__`` and resolves, and the
    stub imports only from the package's own modules (the lazy loader's rule)."""
    stub = ROOT / "sedift_data" / "__init__.pyi"
    imports = [n for n in ast.parse(stub.read_text()).body if isinstance(n, ast.ImportFrom)]
    for node in imports:  # ``from .sub import X as X``: lazy_loader reads nothing else
        assert node.level == 1 and node.module, f"{stub}:{node.lineno}"
        assert all(a.asname in (None, a.name) for a in node.names), f"{stub}:{node.lineno}"
    named = {a.name for node in imports for a in node.names}
    assert named and named <= _public_names(FACE)


def test_model_reads_no_hdf5_directly() -> None:
    for path in (ROOT / "sedift_model").rglob("*.py"):
        text = path.read_text()
        for token in ("h5py", "read_hdf", "HDFStore"):
            assert token not in text, f"{path}: mentions {token}; read shards via sedift_data"


def test_the_checks_catch_violations(tmp_path: pathlib.Path) -> None:
    """The helpers see forbidden, private and circular imports (so the tests above can fail)."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}}
    assert _cycles(graph) == [["a", "b", "c"], ["e"]]
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import torch\n"
        "import sedift_data\n"
        "import sedift_data.weather\n"
        "def f():\n"
        "    from sedift_data.flir._exif import parse_exif\n"
        "    from sedift_data.capture import read_capture\n"
        "    from sedift_data import _paired as p, read_capture, not_public, capture\n"
        "    from . import sibling\n"
        "    return sedift_data.open_dataset, sedift_data.hidden\n"
    )
    imports = list(_imports(probe, "sedift_model.sub.probe"))
    names = [i.module for i in imports]
    assert "torch" in names and "sedift_data.flir._exif" in names
    assert "sedift_model.sub" in names  # the relative import, made absolute
    problems = "\n".join(_data_face_problems(probe, "sedift_model.probe"))  # the CLI's rule
    assert "submodule sedift_data.flir._exif" in problems  # a private submodule
    assert "submodule sedift_data.capture" in problems  # a public one: not the face either
    assert "submodule sedift_data.weather" in problems  # ``import sedift_data.x``
    assert "sedift_data._paired is not in" in problems
    assert "sedift_data.not_public is not in" in problems
    assert "sedift_data.capture is not in" in problems  # a submodule through the face
    assert "sedift_data.hidden is not in" in problems  # an attribute of ``import sedift_data``
    assert "read_capture is not" not in problems and "open_dataset" not in problems
    assert len(problems.splitlines()) == 7, problems
    kernel = tmp_path / "kernel.py"
    kernel.write_text("from sedift_data.errors import SediftError, _hidden\n"
                      "import sedift_data.atomic\n")
    problems = "\n".join(_data_face_problems(kernel, "sedift_model.kernel", (FACE, *KERNEL)))
    assert "sedift_data.errors._hidden is not in" in problems and "SediftError" not in problems
    assert "submodule sedift_data.atomic" in problems  # ``import M`` hides what is used
    assert "submodule sedift_data.errors" in "\n".join(_data_face_problems(kernel, "cli.kernel"))


@pytest.mark.parametrize("module", ["sedift_data", "sedift_cli.data", "sedift_cli.model"])
def test_import_leaves_torch_out(module: str) -> None:
    code = f"import sys, {module}; sys.exit(1 if 'torch' in sys.modules else 0)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, f"importing {module} imported torch: {result.stderr}"
