"""The run-folder layout: the one module that names a run's files."""

from __future__ import annotations

import ast
from pathlib import Path

from lfbd.store._layout import RunLayout

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [
    *sorted((ROOT / "lfbd").rglob("*.py")),
    *sorted(ROOT.glob("plugins/*/src/**/*.py")),
]
#: What RunLayout names: a file's name, or a folder's joined onto a path.
FILE_NAMES = {
    value
    for name, value in vars(RunLayout).items()
    if name.isupper() and isinstance(value, str) and "." in value
}
FOLDER_NAMES = {
    RunLayout.SEARCH,
    RunLayout.EXPORT,
    RunLayout.TENSORBOARD,
    RunLayout.CHECKPOINTS,
    RunLayout.EXPORT_MINARI,
}


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the string constants that are docstrings."""
    found = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
            value = body[0].value
            if isinstance(value, ast.Constant) and isinstance(value.value, str):
                found.add(id(value))
    return found


def _spellings(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docstrings = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            if id(node) in docstrings:
                continue
            if node.value in FILE_NAMES or "checkpoint-" in node.value:
                found.append(f"{node.lineno}: {node.value!r}")
        if (
            isinstance(node, ast.BinOp)
            and isinstance(node.op, ast.Div)
            and isinstance(node.right, ast.Constant)
            and node.right.value in FOLDER_NAMES
        ):
            found.append(f"{node.lineno}: / {node.right.value!r}")
    return found


def test_the_names_are_what_the_docs_list():
    assert {"config.yaml", "archive.npz", "summary.json", ".lfbd-run"} <= FILE_NAMES
    layout = RunLayout("runs/x")
    assert layout.archive == Path("runs/x/archive.npz")
    assert layout.checkpoint(12) == Path("runs/x/checkpoints/checkpoint-0000012.pkl")


def test_no_other_module_spells_a_run_files_name():
    spelled = {
        str(path.relative_to(ROOT)): found
        for path in SOURCES
        if path.name != "_layout.py" and (found := _spellings(path))
    }
    assert not spelled, f"run-file names outside lfbd/store/_layout.py: {spelled}"
