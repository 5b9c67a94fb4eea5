"""The paper side by side: its findings, the checks that test each on runs, and
``lfbd reproduce``.
"""

from lfbd.paper._checks import FINDINGS
from lfbd.paper._findings import Finding
from lfbd.paper._reproduce import findings_markdown, reproduce

__all__ = [
    "FINDINGS",
    "Finding",
    "findings_markdown",
    "reproduce",
]
