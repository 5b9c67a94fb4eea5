"""The root of lfbd's errors.

Every error lfbd raises on purpose derives from [`LfbdError`][lfbd.errors.LfbdError]
and from the built-in class that says what kind of failure it is (``ValueError`` for
bad input, ``LookupError`` for something not found, ``RuntimeError`` for a failure
while running), so that ``except lfbd.LfbdError`` catches every refusal of lfbd's and
``except ValueError`` keeps working. A Ctrl-C stays a ``KeyboardInterrupt``
([`lfbd.runner.RunInterrupted`][lfbd.runner.RunInterrupted]), which is not an error.
"""

from __future__ import annotations

__all__ = ["LfbdError"]


class LfbdError(Exception):
    """An error of lfbd's; its message is one sentence naming the file, field, value
    or plugin at fault and, where there is one, the fix."""
