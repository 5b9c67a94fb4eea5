"""Which matplotlib backend lfbd's figures use, and names drawn as plain text.

lfbd draws into files, so it asks for matplotlib's headless ``Agg`` backend, unless
the backend is already someone else's choice: ``MPLBACKEND`` is set (Jupyter's
kernel sets its inline backend there, so that figures show in the notebook) or
``matplotlib.pyplot`` is already imported (the session has picked one, for example
with IPython's ``%matplotlib``). Used as ``matplotlib.use(backend())`` before
``pyplot`` is imported.
"""

from __future__ import annotations

import os
import sys


def backend() -> str:
    """``"Agg"``, or the backend the user or the host chose (see above)."""
    if os.environ.get("MPLBACKEND"):
        return os.environ["MPLBACKEND"]
    if "matplotlib.pyplot" in sys.modules:
        import matplotlib

        return str(matplotlib.get_backend())
    return "Agg"


def plain_text(text: object) -> str:
    """``text`` for a figure's title, label or legend, drawn as written: a name read
    from a config or a run folder may hold ``$...$``, which matplotlib would parse as
    math text (and a stranger's could make it recurse without end)."""
    return str(text).replace("$", r"\$")
