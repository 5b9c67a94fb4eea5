"""The root of lfbd's errors.

Every error lfbd raises on purpose derives from [`LfbdError`][lfbd.errors.LfbdError]
and from the built-in class that says what kind of failure it is (``ValueError`` for
bad input, ``LookupError`` for something not found, ``RuntimeError`` for a failure
while running), so that ``except lfbd.LfbdError`` catches every refusal of lfbd's and
``except ValueError`` keeps working.

Also here, what a run raises when it stops before its end: a failure after the
search ([`RunNotFinishedError`][lfbd.errors.RunNotFinishedError]), or a Ctrl-C
([`RunInterrupted`][lfbd.errors.RunInterrupted], a ``KeyboardInterrupt``, which is
not an error). Both say the command that continues the run.
"""

from __future__ import annotations

import importlib.util
import signal
from pathlib import Path

__all__ = ["LfbdError", "MissingExtraError", "RunInterrupted", "RunNotFinishedError"]


class LfbdError(Exception):
    """An error of lfbd's; its message is one sentence naming the file, field, value
    or plugin at fault and, where there is one, the fix."""


class MissingExtraError(LfbdError, ImportError):
    """What was asked for needs an optional dependency that is not installed; the
    message names it and the ``pip install`` that adds it."""

    def __init__(self, what: str, package: str, extra: str) -> None:
        super().__init__(
            f"{what} needs {package}, which is not installed: "
            f"pip install 'lfbd[{extra}]'."
        )

    @classmethod
    def unless_installed(cls, module: str, what: str, extra: str) -> None:
        """Raises the error when ``module`` cannot be found (nothing is imported):
        called where the extra is asked for, before any work that it would cost.

        Args:
            module: The top-level module the extra installs (``"plotly"``).
            what: What needs it, the start of the sentence (``"lfbd report"``).
            extra: The lfbd extra that installs it (``"report"``).
        """
        if importlib.util.find_spec(module) is None:
            raise cls(what, module, extra)


class RunNotFinishedError(LfbdError, RuntimeError):
    """A step after the search failed (writing its files, the constraint checks,
    the analysis, the plots, a plugin raising in one of them). Nothing is lost: the
    search is saved (its files, or a signed checkpoint when they could not be
    written), ``summary.json`` lists what is pending, and ``lfbd run --resume PATH``
    finishes the run once the cause is fixed.

    Attributes:
        path: The run folder.
        step: What failed (``"analysis"``, ...).
    """

    def __init__(self, path: Path, step: str, error: BaseException) -> None:
        super().__init__(
            f"The {step} failed ({type(error).__name__}: {error}); the search is "
            f"saved in {path}. Fix the cause, then finish the run with: "
            f"lfbd run --resume {path}"
        )
        self.path = path
        self.step = step


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C or SIGTERM; the message says what was saved and how to
    go on.

    Attributes:
        path: The run folder, or None when nothing was written.
        signum: The signal that stopped it (the command line exits ``128 + signum``:
            130 for Ctrl-C, 143 for SIGTERM).
    """

    def __init__(
        self,
        path: Path | None,
        message: str | None = None,
        signum: int = signal.SIGINT,
    ) -> None:
        if message is None:
            message = (
                f"Interrupted; resume with: lfbd run --resume {path}"
                if path is not None
                else "Interrupted."
            )
        super().__init__(message)
        self.path = path
        self.signum = int(signum)
