"""The one progress rule (sedift_data.progress): bars only where a person watches.

``progress=None`` (every default) draws only when stderr is a terminal, so a run sent to a log
file gets no carriage-return redraws; True always draws, False never. Checked on the source
(every ``progress`` parameter has the one type) and on real bars (``verify_dataset`` and the
``sedift-data verify`` command, with stderr a file or a fake terminal).
"""

from __future__ import annotations

import ast
import io
import pathlib
import sys

import pytest
from click.testing import CliRunner

from sedift_cli.data import cli
from sedift_data import tqdm_disable, verify_dataset
from sedift_data.testing import write_tiny_dataset

ROOT = pathlib.Path(__file__).parents[2]


class FakeTerminal(io.StringIO):
    """A stderr that says it is a terminal (tqdm's ``disable=None`` then draws)."""

    def isatty(self) -> bool:
        return True


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    return write_tiny_dataset(tmp_path_factory.mktemp("p") / "data", n_per_split=(3, 1, 1),
                              size_hw=(8, 8))


def test_tqdm_disable_known_answers() -> None:
    assert (tqdm_disable(None), tqdm_disable(True), tqdm_disable(False)) == (None, False, True)
    with pytest.raises(TypeError, match="True, False or None"):
        tqdm_disable(1)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("progress", "terminal", "drawn"),
    [(None, False, False), (None, True, True), (True, False, True), (False, True, False)],
)
def test_bars_only_where_asked(data: pathlib.Path, monkeypatch: pytest.MonkeyPatch,
                               progress: bool | None, terminal: bool, drawn: bool) -> None:
    err = FakeTerminal() if terminal else io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    report = verify_dataset(data, checksums=False, progress=progress)
    assert report.ok
    text = err.getvalue()
    assert ("\r" in text) == drawn, repr(text)
    assert ("verify" in text) == drawn  # the bar's label: drawn means a real bar
    if not drawn:
        assert text == ""


def test_the_command_sends_no_redraws_into_a_log(data: pathlib.Path) -> None:
    """CliRunner's stderr is no terminal: no bar, with or without --no-progress."""
    for extra in ([], ["--no-progress"]):
        result = CliRunner().invoke(cli, ["verify", str(data), "--no-checksums", *extra])
        assert result.exit_code == 0, result.output
        assert "\r" not in result.stderr and "\r" not in result.output
        assert "result    OK" in result.output


def _progress_params() -> list[tuple[str, ast.arg, ast.expr | None]]:
    """Every parameter named ``progress`` in the three packages, with its default."""
    found = []
    for folder in ("sedift_data", "sedift_model", "cli"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in ast.walk(tree):
                if not isinstance(node, ast.FunctionDef):
                    continue
                a = node.args
                positional = [*a.posonlyargs, *a.args]
                defaults: list[ast.expr | None] = [None] * (len(positional) - len(a.defaults))
                pairs = [*zip(positional, [*defaults, *a.defaults], strict=True),
                         *zip(a.kwonlyargs, a.kw_defaults, strict=True)]
                for arg, default in pairs:
                    if arg.arg in ("progress", "show_progress"):
                        found.append((f"{path.relative_to(ROOT)}:{node.name}", arg, default))
    return found


def test_every_progress_parameter_follows_the_one_rule() -> None:
    params = _progress_params()
    names = {where.split(":")[1] for where, _, _ in params}
    # the public entry points that draw bars (a sample: the scan must see them)
    assert {"build_dataset", "import_aligned", "export_dataset", "prefetch_capture_dirs",
            "synth_session", "verify_dataset", "train", "evaluate"} <= names
    for where, arg, default in params:
        assert arg.arg == "progress", f"{where}: {arg.arg} (the one name is progress)"
        assert arg.annotation is not None and ast.unparse(arg.annotation) == "bool | None", (
            f"{where}: progress: {ast.unparse(arg.annotation) if arg.annotation else '?'}")
        if default is not None:
            assert isinstance(default, ast.Constant) and default.value is None, (
                f"{where}: progress defaults to {ast.unparse(default)}, the rule's is None")
