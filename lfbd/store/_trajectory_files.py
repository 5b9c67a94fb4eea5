"""Reading state-only trajectories from files, with one-sentence errors.

One trajectory (`load_trajectory()`, e.g. a
search query): ``.npy`` (a ``(T, d)`` array), ``.npz`` (one ``(T, d)`` array, or the
array named ``states``), ``.csv`` (one state per row, an optional header row).

A set of demonstrations (`load_demos()`, the config's ``demos: {path: ...}``):
``.npz`` (one ``(T_i, d)`` array per demonstration, in key order; lengths may differ),
``.npy`` (an ``(n, T, d)`` array of equal lengths), or a folder of ``.csv`` files (one
demonstration each, in file-name order).

No file is ever unpickled (numpy's ``allow_pickle=False`` throughout): an object
array, the only way to put demonstrations of different lengths in one ``.npy``, is
refused with a sentence saying to use ``.npz`` or CSV files instead.
"""

from __future__ import annotations

import contextlib
import csv
from pathlib import Path

import numpy as np

from lfbd.errors import LfbdError
from lfbd.utils._safe_read import UnsafeFileError, check_npz, check_regular_file


class TrajectoryFileError(LfbdError, ValueError):
    """A trajectory file is unreadable or malformed; the message names the file."""


def validate_trajectory(
    states: np.ndarray, state_dim: int | None, source: str
) -> np.ndarray:
    """Checks a ``(T, d)`` trajectory and returns it as float64.

    Raises:
        TrajectoryFileError: Not 2-D, fewer than 2 states, wrong state dimension, or
            NaN/inf values; the message names ``source``.
    """
    try:
        states = np.asarray(states, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise TrajectoryFileError(
            f"{source}: values are not numbers ({error})."
        ) from error
    if states.ndim == 1 and state_dim == 1:
        states = states[:, None]
    if states.ndim != 2:
        raise TrajectoryFileError(
            f"{source}: expected one state per row, a (T, d) array, got shape "
            f"{states.shape}."
        )
    if len(states) < 2:
        raise TrajectoryFileError(
            f"{source}: a trajectory needs at least 2 states, got {len(states)}."
        )
    if state_dim is not None and states.shape[1] != state_dim:
        raise TrajectoryFileError(
            f"{source}: states have dimension {states.shape[1]}, but the environment's "
            f"states have dimension {state_dim}."
        )
    bad = ~np.isfinite(states)
    if bad.any():
        row, col = (int(i) for i in np.argwhere(bad)[0])
        raise TrajectoryFileError(
            f"{source}: state {row} (counting from 0), coordinate {col} is "
            f"{states[row, col]} (NaN or inf); every state must be finite."
        )
    return states


def _check_file(path: Path) -> None:
    if not path.is_file():
        looked = "" if path.is_absolute() else f" (looked for {path.absolute()})"
        raise TrajectoryFileError(f"{path}: no such file{looked}.")
    if path.stat().st_size == 0:
        raise TrajectoryFileError(f"{path}: the file is empty.")
    try:  # bounded: a regular file that fits in memory, uncompressed too
        check_npz(path) if path.suffix.lower() == ".npz" else check_regular_file(path)
    except UnsafeFileError as error:
        raise TrajectoryFileError(str(error)) from None


@contextlib.contextmanager
def _reading(path: Path):
    """Turns whatever a malformed file makes numpy raise into one sentence."""
    try:
        yield
    except TrajectoryFileError:
        raise
    except ValueError as error:
        if "Object arrays" not in str(error):
            # Also numpy's answer to a file that is no .npy/.npz at all: it would
            # have to be unpickled.
            raise TrajectoryFileError(
                f"{path}: cannot be read as plain numpy data (ValueError: {error})."
            ) from error
        raise TrajectoryFileError(
            f"{path}: holds an object array, which only unpickling could read, and "
            "lfbd never unpickles a file; save demonstrations of different lengths "
            "as .npz (one array per demonstration) or a folder of .csv files."
        ) from error
    except Exception as error:
        raise TrajectoryFileError(
            f"{path}: cannot be read ({type(error).__name__}: {error})."
        ) from error


def _read_csv(path: Path) -> np.ndarray:
    """The ``(T, d)`` states of a CSV file; a bad row is named by its file line."""
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        rows = [
            (reader.line_num, row)
            for row in reader
            if row and any(c.strip() for c in row)
        ]
    if not rows:
        return np.empty((0, 0))
    try:
        [float(value) for value in rows[0][1]]
    except ValueError:
        rows = rows[1:]  # a header row
    if not rows:
        return np.empty((0, 0))
    width = len(rows[0][1])
    states = np.empty((len(rows), width))
    for position, (line, row) in enumerate(rows):
        if len(row) != width:
            raise TrajectoryFileError(
                f"{path}, line {line}: {len(row)} values, where the rows before it "
                f"have {width}; every row is one state, with the same number of "
                "values."
            )
        for column, value in enumerate(row):
            try:
                states[position, column] = number = float(value)
            except ValueError:
                raise TrajectoryFileError(
                    f"{path}, line {line}: value {column + 1}, {value.strip()!r}, is "
                    "not a number."
                ) from None
            if not np.isfinite(number):
                raise TrajectoryFileError(
                    f"{path}, line {line}: value {column + 1} is {value.strip()} (NaN "
                    "or inf); every state must be finite."
                )
    return states


def load_trajectory(
    path: str | Path, state_dim: int | None = None, *, key: str | None = None
) -> np.ndarray:
    """Reads one ``(T, d)`` state trajectory from ``.npy``, ``.npz`` or ``.csv``.

    Args:
        path: The file.
        state_dim: The dimension its states must have (None: any).
        key: The array to read of an ``.npz`` holding several (a run's
            ``demos.npz``: ``demo_0000``, ``demo_0001``, ...).

    Raises:
        TrajectoryFileError: Missing, empty, unreadable or malformed file, or no
            array ``key``.
    """
    path = Path(path)
    _check_file(path)
    suffix = path.suffix.lower()
    with _reading(path):
        if suffix == ".npy":
            states = np.load(path, allow_pickle=False)
        elif suffix == ".npz":
            with np.load(path, allow_pickle=False) as npz:
                names = list(npz.files)
                if key is not None:
                    if key not in names:
                        raise TrajectoryFileError(
                            f"{path}: holds no array {key!r}; it holds "
                            f"{_listed(names)}."
                        )
                    states = npz[key]
                elif "states" in names:
                    states = npz["states"]
                elif len(names) == 1:
                    states = npz[names[0]]
                else:
                    raise TrajectoryFileError(
                        f"{path}: holds {len(names)} arrays ({_listed(names)}); "
                        "say which one to read (lfbd search: --demo NAME; Python: "
                        "key=NAME)."
                    )
        elif key is not None:
            raise TrajectoryFileError(
                f"{path}: only an .npz holds named arrays; drop the key {key!r}."
            )
        elif suffix == ".csv":
            states = _read_csv(path)
        else:
            raise TrajectoryFileError(
                f"{path}: unknown trajectory format {suffix!r}; use .npy, .npz or .csv."
            )
    return validate_trajectory(states, state_dim, str(path))


def _listed(names: list[str], shown: int = 4) -> str:
    """``a, b, c, d, … (28 in all)``: the first names of a long list."""
    if len(names) <= shown:
        return ", ".join(names)
    return ", ".join(names[:shown]) + f", … ({len(names)} in all)"


def load_demos(path: str | Path, state_dim: int | None = None) -> list[np.ndarray]:
    """Reads a set of demonstrations (see the module docstring).

    Returns:
        ``n`` arrays of shape ``(T_i, state_dim)``.

    Raises:
        TrajectoryFileError: Missing, empty, unreadable or malformed file; the
            message names the file and, for one bad demonstration, which one.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.csv"))
        if not files:
            raise TrajectoryFileError(f"{path}: the folder holds no .csv files.")
        return [load_trajectory(f, state_dim) for f in files]
    _check_file(path)
    suffix = path.suffix.lower()
    with _reading(path):
        if suffix == ".npz":
            with np.load(path, allow_pickle=False) as npz:
                named = [(key, npz[key]) for key in npz.files]
        elif suffix == ".npy":
            array = np.load(path, allow_pickle=False)
            if array.ndim != 3:
                raise TrajectoryFileError(
                    f"{path}: expected an (n, T, d) array, got shape {array.shape} "
                    "(demonstrations of different lengths go in an .npz)."
                )
            named = [(str(i), a) for i, a in enumerate(array)]
        elif suffix == ".csv":
            return [load_trajectory(path, state_dim)]
        else:
            raise TrajectoryFileError(
                f"{path}: unknown demonstrations format {suffix!r}; use .npz, .npy or "
                "a folder of .csv files."
            )
    if not named:
        raise TrajectoryFileError(f"{path}: holds no demonstrations.")
    return [
        validate_trajectory(states, state_dim, f"{path} [demonstration {key!r}]")
        for key, states in named
    ]
