"""The paper side by side: its findings, the checks that test each on runs, and
``lfbd reproduce``.
"""

from typing import TYPE_CHECKING

from lfbd.utils._lazy import lazy_attributes

if TYPE_CHECKING:
    from lfbd.paper._checks import FINDINGS
    from lfbd.paper._findings import Finding
    from lfbd.paper._reproduce import findings_markdown, reproduce

__all__ = [
    "FINDINGS",
    "Finding",
    "findings_markdown",
    "reproduce",
]

__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        "FINDINGS": "_checks",
        "Finding": "_findings",
        "findings_markdown": "_reproduce",
        "reproduce": "_reproduce",
    },
)
