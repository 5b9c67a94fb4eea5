"""The ``lfbd`` command line.

```console
lfbd run planning-multimodal --set evaluations=20000 --seed 1 --out runs/demo
lfbd render runs/highway-multimodal --elite 0
lfbd search runs/planning-multimodal --constraint planning-second-obstacle
lfbd search runs/planning-multimodal --match-demo demo.csv --n 5
lfbd search runs/planning-multimodal --likelihood most --n 10
lfbd analyse runs/planning-multimodal
lfbd plot runs/planning-multimodal
lfbd export runs/planning-multimodal --valid-only
lfbd ablate encodings --seeds 0 1 --set evaluations=20000
lfbd reproduce --quick --out reproduce-quick
lfbd plugins
lfbd experiments
```

"""

from __future__ import annotations

import argparse
import errno
import gc
import os
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from lfbd.cli._commands import HANDLERS
from lfbd.cli._parser import build_parser
from lfbd.errors import LfbdError, RunNotFinishedError
from lfbd.registry import _plugins as plugins

#: Bad input: one sentence on stderr names the file, field or value at fault.
EXIT_BAD_INPUT = 2


#: What the machine, not lfbd, refuses: one sentence naming the file, exit code 2.
_MACHINE_ERRNOS = {
    errno.ENOSPC: "free some space, then run the command again",
    errno.EDQUOT: "free some space, then run the command again",
    errno.EROFS: "write elsewhere (--out) or make the folder writable",
    errno.EACCES: "check its permissions (or write elsewhere with --out)",
    errno.EPERM: "check its permissions (or write elsewhere with --out)",
    errno.ENAMETOOLONG: "use a shorter name",
}


def _machine_sentence(error: Exception) -> str | None:
    """One sentence for a full disk, a read-only folder, a name too long; None for
    any other error."""
    if not isinstance(error, OSError) or error.errno not in _MACHINE_ERRNOS:
        return None
    where = f"{str(error.filename)!r}: " if error.filename else ""
    reason = error.strerror or os.strerror(error.errno)
    return f"{where}{reason}; {_MACHINE_ERRNOS[error.errno]}."


def _is_bad_input(error: Exception) -> bool:
    """Whether ``error`` is one of lfbd's one-sentence refusals (exit code 2): an
    [`LfbdError`][lfbd.errors.LfbdError], or a ``ValueError`` / missing file a plugin
    raised about its input."""
    return isinstance(error, LfbdError | ValueError | FileNotFoundError)


def _hide_plugin_arguments(
    argv: list[str], parser: argparse.ArgumentParser
) -> list[str]:
    """``argv`` up to a plugin command's name: what follows is the plugin's to
    parse (argparse would take its ``--help`` or options for lfbd's own)."""
    commands: dict[str, Any] = next(
        a.choices for a in parser._actions if isinstance(a.choices, dict)
    )
    for i, token in enumerate(argv):
        if token.startswith("-"):
            continue
        if token in commands and token not in HANDLERS:
            return argv[: i + 1]
        break
    return argv


def _unrecognized(command: str, unknown: list[str]) -> str:
    """argparse's message for unknown arguments, plus, for the commands that take
    ``--set``, the override an unknown ``--option`` most likely meant."""
    message = f"unrecognized arguments: {' '.join(unknown)}"
    option = next((token for token in unknown if token.startswith("--")), None)
    if command not in ("run", "ablate") or option is None:
        return message
    import difflib

    from lfbd.config._schema import ExperimentConfig

    key, _, value = option[2:].partition("=")
    if not value:
        after = unknown[unknown.index(option) + 1 :]
        value = after[0] if after and not after[0].startswith("-") else "VALUE"
    keys = list(ExperimentConfig.model_fields)
    close = difflib.get_close_matches(key.replace("-", "_"), keys, n=1, cutoff=0.5)
    if close:
        return f"{message}; a config key is set with --set: --set {close[0]}={value}"
    example = "(e.g. --set evaluations=20000)"
    return f"{message}; config keys are set with --set KEY=VALUE {example}"


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the CLI; returns the exit code (2 for bad input)."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args, unknown = parser.parse_known_args(_hide_plugin_arguments(argv, parser))
    if unknown:
        parser.error(_unrecognized(args.command, unknown))
    try:
        if args.command not in HANDLERS:  # a command from the lfbd.commands group
            at = argv.index(args.command)
            return int(plugins.load("commands", args.command)(argv[at + 1 :]) or 0)
        return HANDLERS[args.command](args)
    except BrokenPipeError:  # `lfbd plugins | head`: the reader has gone
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error at exit
        return 141
    except RunNotFinishedError as error:  # a step after the search: nothing lost
        if args.debug:
            raise
        print(f"lfbd: error: {error} (--debug shows the traceback)", file=sys.stderr)
        return 1
    except Exception as error:
        machine = _machine_sentence(error)
        if args.debug or (machine is None and not _is_bad_input(error)):
            raise
        print(f"lfbd: error: {machine or error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as interrupt:
        print(f"lfbd: {str(interrupt) or 'interrupted'}", file=sys.stderr)
        return 128 + int(getattr(interrupt, "signum", 2))  # 130 Ctrl-C, 143 SIGTERM


def console_main() -> NoReturn:
    """The ``lfbd`` command: `main()`, then a quick exit.

    The process ends right after, so the interpreter's last garbage collection over
    every object the imports made (numba, scikit-learn, ribs, torch) is skipped:
    that collection alone took a quarter of a second to a second. Only the console
    command does this; ``main(argv)`` called from Python leaves the collector alone.
    """
    code = main()
    gc.freeze()  # objects alive now are not traversed again at exit
    sys.exit(code)
