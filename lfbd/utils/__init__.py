"""Helpers every layer uses: atomic writes, bounded readers of untrusted files,
safe YAML, the memory and thread budgets, seeding and the matplotlib backend.

A plugin uses the names below; the modules behind them are lfbd's own.
"""

from typing import TYPE_CHECKING

from lfbd.utils._lazy import lazy_attributes

if TYPE_CHECKING:
    from lfbd.utils._atomic import atomic_path, atomic_write_text, make_folder
    from lfbd.utils._matplotlib_backend import backend
    from lfbd.utils._seeding import rollout_seeds
    from lfbd.utils._threads import cpu_share, limit_threads

__all__ = [
    "atomic_path",
    "atomic_write_text",
    "backend",
    "cpu_share",
    "limit_threads",
    "make_folder",
    "rollout_seeds",
]

__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        "atomic_path": "_atomic",
        "atomic_write_text": "_atomic",
        "make_folder": "_atomic",
        "backend": "_matplotlib_backend",
        "rollout_seeds": "_seeding",
        "cpu_share": "_threads",
        "limit_threads": "_threads",
    },
)
