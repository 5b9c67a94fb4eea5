"""Before the search: everything a run will save can be saved and read back.

A plugin whose state cannot be saved must cost its author a second, not a search.
Right after the encoder is fitted and the archive and emitters are built,
[`check_saveable()`][lfbd._preflight.check_saveable] tries each thing the run writes:

- the encoder's state, through ``encoder.json`` / ``encoder.npz`` and back
  ([`lfbd.store.check_round_trip()`][lfbd.store.check_round_trip]);
- the archive, through ``archive.npz`` and back (in a private temporary folder,
  removed at once): its fields (the run's
  extra fields ``valid`` and ``log_likelihood`` included) must be numeric, as
  ``allow_pickle=False`` reads them, and the registered archive must rebuild from the
  header;
- the checkpoint: the archive, each emitter and the encoder must pickle (a
  checkpoint is the one pickle lfbd writes, signed, for ``lfbd run --resume``).

Each refusal is one sentence naming the plugin, what cannot be saved and why.
"""

from __future__ import annotations

import io
import pickle
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from lfbd._loop import Components, RunState
from lfbd.errors import LfbdError
from lfbd.store import EXTRA_FIELDS
from lfbd.store._archive_file import load_archive, save_archive
from lfbd.store._checkpoints import check_key
from lfbd.store._encoder_files import check_round_trip
from lfbd.store._layout import RunLayout


class StateNotSaveableError(LfbdError, ValueError):
    """A plugin's state would not survive the run folder or a checkpoint; the message
    names the plugin, what and why."""


def check_saveable(
    components: Components, state: RunState, *, checkpoints: bool = True
) -> None:
    """Refuses a run whose encoder, archive or checkpoint could not be saved.

    Args:
        components: The built run (fitted encoder).
        state: Its fresh state (empty archive, emitters).
        checkpoints: Also check what a checkpoint pickles, and the key that signs
            it (runs with a folder).

    Raises:
        lfbd.store.CheckpointError: The signing key cannot be made or used.
        lfbd.store.EncoderStateError: The encoder's state.
        StateNotSaveableError: The archive or a checkpoint.
    """
    config = components.config
    check_round_trip(components.encoder, config.encoder.name, components.demos)
    _check_archive_file(components, state)
    if checkpoints:
        check_key()  # else the run would stop at its first checkpoint
        parts: list[tuple[str, Any]] = [
            (f"archive {config.archive.name!r}", state.archive)
        ]
        for section, emitter in zip(
            config.emitters, state.scheduler.emitters, strict=False
        ):
            parts.append((f"emitter {section.name!r}", emitter))
        parts.append((f"encoder {config.encoder.name!r}", components.encoder))
        for label, part in parts:
            _check_pickles(label, part)


def _check_archive_file(components: Components, state: RunState) -> None:
    """Writes the (empty) archive as ``archive.npz`` would hold it and reads it
    back."""
    config = components.config
    name = config.archive.name
    fields = state.archive.data()
    for field, values in fields.items():
        if np.asarray(values).dtype.kind not in "biufc":
            raise StateNotSaveableError(
                f"archive {name!r} has the field {field!r} of dtype "
                f"{np.asarray(values).dtype}, which archive.npz cannot hold without "
                "pickle; keep archive fields numeric."
            )
    try:
        with tempfile.TemporaryDirectory(prefix="lfbd-preflight-") as scratch:
            path = Path(scratch) / RunLayout.ARCHIVE
            save_archive(
                path,
                state.archive,
                archive_type=name,
                archive_kwargs=config.archive.kwargs,
                encoder=config.encoder.name,
                measure_space=components.encoder.measure_space,
                extra_fields=EXTRA_FIELDS,
                qd_score_offset=components.environment.qd_score_offset,
            )
            back = load_archive(path)
    except Exception as error:  # any failure is named in one sentence
        raise StateNotSaveableError(
            f"archive {name!r} cannot be saved into a run folder and read back, so "
            f"its run would be lost after the search ({type(error).__name__}: "
            f"{error})."
        ) from error
    missing = set(fields) - set(back.data())
    if missing:
        raise StateNotSaveableError(
            f"archive {name!r} loses its field(s) {', '.join(sorted(missing))} once "
            "saved and read back."
        )


def _check_pickles(label: str, part: Any) -> None:
    try:
        pickle.dump(part, _Discard(), protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as error:
        raise StateNotSaveableError(
            f"{label} ({type(part).__name__}) cannot be saved in a checkpoint, so a "
            f"stopped run could not be resumed ({type(error).__name__}: {error}); "
            "keep its attributes plain data, arrays or picklable objects."
        ) from error


class _Discard(io.RawIOBase):
    """A file that counts nothing and keeps nothing (pickling to measure)."""

    def writable(self) -> bool:
        return True

    def write(self, data: Any) -> int:
        return memoryview(data).nbytes
