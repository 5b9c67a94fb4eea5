"""Run folders of older lfbd versions, converted to today's files.

lfbd before 0.1 pickled its fitted encoder as ``encoder.pkl``. Opening a pickle can run
any code, so [`load_run()`][lfbd.load_run] refuses such a folder and points here; this
is the one module of lfbd that unpickles a file a user vouched for.
"""

from __future__ import annotations

import pickle
from pathlib import Path

from lfbd.config._loading import load_config
from lfbd.encoders import Encoder
from lfbd.store._encoder_files import save_encoder
from lfbd.store._run_folder import RunFolder, RunFolderError


def convert_pickled_run(path: str | Path) -> Path:
    """Rewrites the ``encoder.pkl`` of a run folder made by an older lfbd as
    ``encoder.json`` + ``encoder.npz`` and removes the pickle.

    Unpickling runs whatever code the file holds: call this only on folders you made
    yourself (``lfbd convert-run RUN --trust-pickle``).

    Returns:
        The folder.
    """
    with RunFolder.open(path) as folder:
        pickled = folder.layout.legacy_encoder
        if not pickled.is_file():
            raise RunFolderError(
                f"{str(folder.path)!r} holds no encoder.pkl to convert."
            )
        config = load_config(folder.layout.config)
        with open(pickled, "rb") as handle:
            encoder = pickle.load(handle)  # the user vouched for this file
        if not isinstance(encoder, Encoder):
            raise RunFolderError(
                f"{str(pickled)!r} holds a {type(encoder).__name__}, not an encoder."
            )
        save_encoder(encoder, config.encoder.name, folder.path)
        pickled.unlink()
        return folder.path
