"""Which matplotlib backend lfbd's figures use.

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
