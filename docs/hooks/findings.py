"""mkdocs hook: ``<!-- lfbd-findings: PATH -->`` in a page becomes the findings of the
``findings.json`` at PATH (written by ``lfbd reproduce``), rendered by the same code
as its ``report.md``, so the page shows what the run measured and nothing typed."""

from __future__ import annotations

import json
import re
from pathlib import Path

from lfbd.paper import findings_markdown

_MARKER = re.compile(r"<!-- lfbd-findings: (\S+) -->")


def _findings(path: str) -> str:
    records = json.loads(Path(path).read_text())
    return findings_markdown(records, level=3)


def on_page_markdown(markdown: str, **_: object) -> str:
    return _MARKER.sub(lambda match: _findings(match.group(1)), markdown)
