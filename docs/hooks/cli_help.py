"""mkdocs hook: ``<!-- lfbd-help: COMMAND -->`` in a page becomes that command's
``--help`` text, taken from the argument parser itself, so the CLI page cannot go
stale."""

from __future__ import annotations

import re

from lfbd.cli._parser import build_parser

_MARKER = re.compile(r"<!-- lfbd-help: ([a-z-]+) -->")


def _help(command: str) -> str:
    parser = build_parser()
    subparsers = next(
        action
        for action in parser._actions
        if action.choices and command in action.choices
    )
    text = subparsers.choices[command].format_help()
    return f"```text\n{text.rstrip()}\n```"


def on_page_markdown(markdown: str, **_: object) -> str:
    return _MARKER.sub(lambda match: _help(match.group(1)), markdown)
