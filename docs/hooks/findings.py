"""mkdocs hook: ``<!-- lfbd-findings: PATH -->`` in a page becomes the findings of the
``findings.json`` at PATH (written by ``lfbd reproduce``), and ``<!-- lfbd-tables: PATH
-->`` the paper's tables beside ours of its ``tables.json``, each rendered by the same
code as its ``report.md``, so the page shows what the run measured and nothing typed."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from lfbd.paper import findings_markdown
from lfbd.paper._tables import tables_markdown

_MARKER = re.compile(r"<!-- lfbd-(findings|tables): (\S+) -->")


def _rendered(kind: str, path: str, page_folder: Path) -> str:
    records = json.loads(Path(path).read_text())
    if kind == "tables":
        return tables_markdown(records, level=3)
    # A finding's figure lies beside its findings.json: linked from the page.
    figures = os.path.relpath(Path(path).resolve().parent, page_folder) + "/"
    return findings_markdown(records, level=3, figures=figures)


def on_page_markdown(markdown: str, *, page: Any, **_: object) -> str:
    folder = Path(page.file.abs_src_path).resolve().parent
    return _MARKER.sub(
        lambda match: _rendered(match.group(1), match.group(2), folder), markdown
    )
