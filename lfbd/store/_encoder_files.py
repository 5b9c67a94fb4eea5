"""Saving a fitted encoder without pickle: ``encoder.json`` plus ``encoder.npz``.

``encoder.json`` holds the format version, the encoder's registry name, its
hyper-parameters (``get_params()``) and the JSON part of its fitted state;
``encoder.npz`` the array part, read back with ``allow_pickle=False``. Loading builds
the class registered under that name (entry points or
[`lfbd.registry.register()`][lfbd.registry.register] only, never an import path from the
file) and hands it the state through
[`Encoder.set_state()`][lfbd.encoders.Encoder.set_state]. Nothing in either file can
make Python run code.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from lfbd.encoders import Encoder
from lfbd.errors import LfbdError
from lfbd.registry import _plugins as plugins
from lfbd.store._layout import RunLayout
from lfbd.utils._atomic import atomic_path, atomic_write_text
from lfbd.utils._safe_read import UnsafeFileError, check_npz, read_json

#: The files [`save_encoder()`][lfbd.store.save_encoder] writes into a folder.
ENCODER_FILES = (RunLayout.ENCODER_JSON, RunLayout.ENCODER_NPZ)
_FORMAT = 1


class EncoderFileError(LfbdError, ValueError):
    """A saved encoder cannot be read; the message names the file and why."""


class EncoderNotFoundError(LfbdError, FileNotFoundError):
    """The folder holds no ``encoder.json``."""


class EncoderStateError(LfbdError, ValueError):
    """A fitted encoder's state would not survive a save and a load; the message
    names what and the fix."""


def _plain(value: Any) -> Any:
    """``value`` with tuples as lists and numpy scalars as Python numbers."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def _serialised(encoder: Encoder, name: str) -> tuple[str, dict[str, Any]]:
    """``(encoder.json's text, encoder.npz's arrays)`` of a fitted encoder.

    Raises:
        TypeError: Its state holds something that is not plain data or a numeric
            array; the message names it and the fix.
    """
    meta, state_arrays = encoder.get_state()
    arrays: dict[str, Any] = dict(state_arrays)  # savez takes them as **kwargs
    header = {
        "format": _FORMAT,
        "encoder": name,
        "params": _plain(encoder.get_params(deep=False)),
        "state": _plain(meta),
    }
    text = json.dumps(header, indent=1, allow_nan=True) + "\n"
    for key, array in arrays.items():
        if np.asarray(array).dtype.kind not in "biuf":
            raise TypeError(
                f"{type(encoder).__name__}.get_state() returned array {key!r} of dtype "
                f"{np.asarray(array).dtype}; only numeric and bool arrays are saved."
            )
    return text, arrays


def check_round_trip(encoder: Encoder, name: str, trajectories: Any) -> None:
    """Refuses a fitted encoder whose state would not survive its run folder, so that
    a run learns it before its search, not after.

    The state is written as ``encoder.json`` / ``encoder.npz`` would hold it (in
    memory), read back into a fresh instance with ``set_state``, and both encode
    ``trajectories``.

    Args:
        encoder: The fitted encoder.
        name: Its name in the config (for messages).
        trajectories: What to encode, e.g. the demonstrations.

    Raises:
        EncoderStateError: The state cannot be saved (the message names the
            attribute, its type and the fix), or the encoder read back gives other
            codes or likelihoods.
    """
    label = type(encoder).__name__
    try:
        text, arrays = _serialised(encoder, name)
        header = json.loads(text)
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        buffer.seek(0)
        with np.load(buffer, allow_pickle=False) as npz:
            back = {key: npz[key] for key in npz.files}
        fresh = type(encoder)(**header["params"]).set_state(header["state"], back)
    except (TypeError, ValueError, KeyError) as error:
        raise EncoderStateError(
            f"encoder {name!r} ({label}) cannot be saved into a run folder, so its "
            f"run would be lost after the search: {error}"
        ) from error
    codes, likelihood = encoder.encode_and_score(trajectories)
    codes_back, likelihood_back = fresh.encode_and_score(trajectories)
    same = np.array_equal(codes, codes_back) and np.allclose(
        likelihood, likelihood_back, rtol=1e-9, atol=1e-12, equal_nan=True
    )
    if not same:
        raise EncoderStateError(
            f"encoder {name!r} ({label}) gives other codes or likelihoods once its "
            "state is saved and read back: its get_state() / set_state() must keep "
            "everything fit learned."
        )


def save_encoder(
    encoder: Encoder,
    name: str,
    folder: str | Path,
) -> list[Path]:
    """Writes a fitted encoder as ``encoder.json`` and ``encoder.npz`` in ``folder``,
    each atomically ([`lfbd.utils`][lfbd.utils]).

    Args:
        encoder: A fitted encoder.
        name: Its registry name (what [`load_encoder()`][lfbd.store.load_encoder]
            builds).
        folder: Where to write.

    Returns:
        The paths written.
    """
    folder = Path(folder)
    text, arrays = _serialised(encoder, name)
    json_path, npz_path = (folder / f for f in ENCODER_FILES)
    with atomic_path(npz_path) as tmp, open(tmp, "wb") as handle:
        np.savez(handle, **arrays)
    atomic_write_text(json_path, text)
    return [json_path, npz_path]


def load_encoder(folder: str | Path) -> Encoder:
    """Reads an encoder written by [`save_encoder()`][lfbd.store.save_encoder].

    Raises:
        EncoderNotFoundError: ``folder`` holds no ``encoder.json`` (a
            `FileNotFoundError`).
        EncoderFileError: A file is damaged, names an unregistered encoder or holds
            a state the encoder refuses; the message names the file.
    """
    folder = Path(folder)
    json_path, npz_path = (folder / f for f in ENCODER_FILES)
    if not json_path.is_file():
        raise EncoderNotFoundError(f"{str(folder)!r} holds no encoder.json.")
    try:
        header = read_json(json_path)
    except UnsafeFileError as error:
        raise EncoderFileError(str(error)) from None
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise EncoderFileError(f"{str(json_path)!r} is not valid JSON.") from error
    if not isinstance(header, dict) or header.get("format") != _FORMAT:
        raise EncoderFileError(
            f"{str(json_path)!r} is not an lfbd encoder file of format {_FORMAT}."
        )
    name = header.get("encoder")
    if not isinstance(name, str) or ":" in name:
        raise EncoderFileError(
            f"{str(json_path)!r} names encoder {name!r}, which is not a registered "
            "encoder name."
        )
    try:
        cls = plugins.load("encoders", name)
    except plugins.PluginError as error:
        raise EncoderFileError(f"{str(json_path)!r}: {error}") from error
    params, meta = header.get("params"), header.get("state")
    if not isinstance(params, dict) or not isinstance(meta, dict):
        raise EncoderFileError(f"{str(json_path)!r} lacks its params or state.")
    try:  # the same checks a config section gets: names and types of parameters
        plugins.check_kwargs("encoders", name, cls, params, where=f"{json_path} params")
    except plugins.PluginParameterError as error:
        raise EncoderFileError(str(error)) from error
    try:
        check_npz(npz_path)
    except FileNotFoundError:
        raise EncoderFileError(f"{str(npz_path)!r} is missing.") from None
    except UnsafeFileError as error:
        raise EncoderFileError(
            f"{str(npz_path)!r} is missing, damaged or not a plain .npz file: "
            f"it {error.reason}."
        ) from None
    try:
        with np.load(npz_path, allow_pickle=False) as npz:
            arrays = {key: npz[key] for key in npz.files}
    except Exception as error:  # OSError, BadZipFile, ValueError (pickled data), ...
        raise EncoderFileError(
            f"{str(npz_path)!r} is missing, damaged or not a plain .npz file "
            f"({type(error).__name__})."
        ) from error
    try:
        encoder = cls(**params).set_state(meta, arrays)
    except (TypeError, ValueError, KeyError, IndexError) as error:
        raise EncoderFileError(
            f"{str(json_path)!r} does not hold a valid {name!r} encoder: "
            f"{type(error).__name__}: {error}"
        ) from error
    if not isinstance(encoder, Encoder):
        raise EncoderFileError(f"{str(json_path)!r}: {name!r} is not an lfbd encoder.")
    return encoder
