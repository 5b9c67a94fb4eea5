"""YAML from strangers: ``yaml.safe_load`` plus limits on nesting and expanded size.

``yaml.safe_load`` builds no Python objects beyond plain data, but it keeps aliases as
shared references, so a few hundred bytes of nested aliases (a "billion laughs" file)
stand for a document of billions of nodes: anything that copies or walks the result
(merging, validation, ``yaml.safe_dump``) then runs out of memory. Deep nesting makes
PyYAML's recursive composer raise ``RecursionError``. `load()` refuses both with
one sentence before the document is used.

Example:

```python
from lfbd.utils._safe_yaml import load

load("{name: gmm-topm, m: 4}", "--set encoder=...")   # {'name': 'gmm-topm', 'm': 4}
```

"""

from __future__ import annotations

import re
from typing import Any

import yaml

from lfbd.errors import LfbdError
from lfbd.utils._safe_read import TreeCycleError, measure_tree

#: Deepest nesting of mappings and lists accepted.
MAX_DEPTH = 64
#: Most nodes (scalars, mappings, lists) accepted, with every alias expanded.
MAX_NODES = 200_000


class UnsafeYAMLError(LfbdError, ValueError):
    """A YAML text is invalid, nested too deeply or expands too far."""


class _TooDeep(yaml.YAMLError):
    pass


class _LimitedLoader(yaml.SafeLoader):
    """A SafeLoader whose composer refuses nesting beyond
    `MAX_DEPTH`."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):  # type: ignore[override]
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise _TooDeep(f"line {mark.line + 1}")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# YAML 1.1 (PyYAML's) reads ``1e-6`` as a string: its floats need a dot. YAML 1.2, and
# every user typing ``--set encoder.reg_covar=1e-6``, mean a number.
_LimitedLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"^[-+]?(?:[0-9][0-9_]*|[0-9][0-9_]*\.[0-9_]*|\.[0-9_]+)[eE][-+]?[0-9]+$"
    ),
    list("-+0123456789."),
)


def _one_line(error: yaml.YAMLError) -> str:
    """PyYAML's multi-line message as one clause: the problem and where it is."""
    problem = getattr(error, "problem", None)
    mark = getattr(error, "problem_mark", None)
    if problem is None:
        return " ".join(str(error).split())
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
    context = getattr(error, "context", None)
    return f"{context + ': ' if context else ''}{problem}{where}"


def load(text: str, source: str) -> Any:
    """Parses ``text`` as YAML into plain data (dicts, lists, scalars).

    Args:
        text: The YAML text.
        source: What the text is (a file name, ``--set key=value``) for messages.

    Raises:
        UnsafeYAMLError: Invalid YAML, nesting deeper than
            `MAX_DEPTH` or more than
            `MAX_NODES` nodes once aliases are expanded; the
            message names ``source``.
    """
    try:
        loader = _LimitedLoader(text)  # reads the text: may refuse a character
    except yaml.YAMLError as error:
        raise UnsafeYAMLError(
            f"{source} is not valid YAML: {_one_line(error)}."
        ) from error
    try:
        value = loader.get_single_data()
    except _TooDeep as error:
        raise UnsafeYAMLError(
            f"{source} is nested deeper than {MAX_DEPTH} levels ({error}); "
            "refusing to load it."
        ) from error
    except yaml.YAMLError as error:
        raise UnsafeYAMLError(
            f"{source} is not valid YAML: {_one_line(error)}."
        ) from error
    except RecursionError as error:  # pragma: no cover - the depth limit comes first
        raise UnsafeYAMLError(f"{source} is nested too deeply.") from error
    finally:
        loader.dispose()
    try:
        nodes, depth = measure_tree(value)
    except TreeCycleError:
        raise UnsafeYAMLError(
            f"{source} holds an alias inside its own anchor (it would be infinite); "
            "refusing to load it."
        ) from None
    if depth > MAX_DEPTH:
        raise UnsafeYAMLError(
            f"{source} is nested deeper than {MAX_DEPTH} levels once its aliases are "
            "expanded; refusing to load it."
        )
    if nodes > MAX_NODES:
        raise UnsafeYAMLError(
            f"{source} expands to more than {MAX_NODES} values (aliases included); "
            "refusing to load it."
        )
    return value
