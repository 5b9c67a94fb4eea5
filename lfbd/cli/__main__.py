"""``python -m lfbd.cli``: the ``lfbd`` command."""

from lfbd.cli import console_main

if __name__ == "__main__":
    console_main()
