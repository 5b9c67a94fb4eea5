"""The ``lfbd`` command: its parser, its subcommands and their exit codes.

[`main()`][lfbd.cli.main] runs one command line and returns its exit status;
``console_main()`` is the ``lfbd`` console script (and ``python -m lfbd.cli``).
"""

from lfbd.cli._commands import EXIT_RUNS_FAILED
from lfbd.cli._main import EXIT_BAD_INPUT, console_main, main

__all__ = ["EXIT_BAD_INPUT", "EXIT_RUNS_FAILED", "console_main", "main"]
