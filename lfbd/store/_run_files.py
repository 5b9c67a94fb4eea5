"""The files of a run folder, written and checked one by one: its inputs
(``demos.npz``, ``config.yaml``), the search's outputs (archive, encoder, then
``summary.json``, written last), the summary's state (complete, finished), and the
search results under ``RUN/search``. Every file goes through
[`lfbd.utils`][lfbd.utils]; `lfbd.store._run_folder` owns the folder
itself (created, locked, read back)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml
from ribs.archives import ArchiveBase

from lfbd.config._schema import ExperimentConfig
from lfbd.encoders import Encoder
from lfbd.errors import LfbdError
from lfbd.store._archive_file import EXTRA_FIELDS, save_archive
from lfbd.store._encoder_files import save_encoder
from lfbd.store._layout import RunLayout
from lfbd.trajectories import TrajectoryBatch
from lfbd.utils._atomic import atomic_path, atomic_write_text, make_folder
from lfbd.utils._npz import save_npz
from lfbd.utils._safe_read import MAX_TEXT_BYTES, check_regular_file, read_json


class SummaryFileError(LfbdError, ValueError):
    """A field of ``summary.json`` that lfbd acts on has the wrong type; the message
    names the file, the field and the value."""


#: The fields of ``summary.json`` that lfbd acts on (resume, the post-run steps, a
#: sweep's bookkeeping), and the type each must have.
SUMMARY_FIELDS: dict[str, type] = {
    "completed": bool,
    "pending": list,
    "failed": dict,
    "timing": dict,
    "analysis": dict,
}


def check_summary(figures: dict[str, Any], path: str | Path) -> dict[str, Any]:
    """``figures`` (a summary read from ``path``), refused when a field lfbd acts on
    has the wrong type (`SUMMARY_FIELDS`; ``pending`` lists step names).

    Raises:
        SummaryFileError: Naming the file, the field and its value.
    """
    for key, kind in SUMMARY_FIELDS.items():
        if key not in figures:
            continue
        value = figures[key]
        steps = value if key == "pending" and isinstance(value, list) else []
        wrong = not isinstance(value, kind) or not all(
            isinstance(step, str) for step in steps
        )
        if wrong:
            shown = repr(value)
            shown = shown if len(shown) <= 60 else shown[:57] + "..."
            expected = "a list of step names" if key == "pending" else kind.__name__
            raise SummaryFileError(
                f"{str(path)!r}: {key} = {shown} is not {expected}; this summary was "
                "not written by lfbd."
            )
    return figures


def read_summary(path: str | Path) -> dict[str, Any] | None:
    """The run's ``summary.json``, or None when it has none or it is not JSON.

    Raises:
        SummaryFileError: A field lfbd acts on has the wrong type (`check_summary`).
    """
    summary = RunLayout(Path(path)).summary
    if not summary.is_file():
        return None
    try:
        figures = read_json(summary)
    except (OSError, ValueError):
        return None
    return check_summary(figures, summary) if isinstance(figures, dict) else None


def is_finished(path: str | Path) -> bool:
    """Whether the run in ``path`` is done: search complete and no post-run step
    (analysis, plots) pending. What ``lfbd ablate`` asks before running a cell."""
    figures = read_summary(path) or {"completed": False}
    return figures.get("completed", True) is not False and not figures.get("pending")


def is_complete(path: str | Path) -> bool:
    """Whether the run in ``path`` finished its search (its ``summary.json`` says
    ``completed``)."""
    figures = read_summary(path)
    return figures is not None and figures.get("completed") is True


def write_inputs(
    demos: TrajectoryBatch, config: ExperimentConfig, layout: RunLayout
) -> None:
    """Writes what a run starts from: the demonstrations the encoder is fitted on
    (``demos.npz``) and the resolved config (``config.yaml``), each atomically."""
    with atomic_path(layout.demos) as tmp, open(tmp, "wb") as handle:
        arrays: dict[str, Any] = {f"demo_{i:04d}": d for i, d in enumerate(demos)}
        save_npz(handle, arrays)
    atomic_write_text(layout.config, yaml.safe_dump(config.to_dict(), sort_keys=False))


def write_summary(summary: dict[str, Any], path: Path) -> None:
    """Writes ``summary.json`` into the run folder ``path`` atomically."""
    atomic_write_text(RunLayout(path).summary, json.dumps(summary, indent=2) + "\n")


def write_search_outputs(
    path: Path,
    *,
    config: ExperimentConfig,
    archive: ArchiveBase,
    encoder: Encoder,
    summary: dict[str, Any],
    qd_score_offset: float,
) -> None:
    """Writes what the search produced into the run folder ``path``: archive and
    encoder, then the summary (``metrics.csv`` is the ``metrics-csv`` callback's)."""
    save_archive(
        RunLayout(path).archive,
        archive,
        archive_type=config.archive.name,
        archive_kwargs=config.archive.kwargs,
        encoder=config.encoder.name,
        measure_space=encoder.measure_space,
        extra_fields=EXTRA_FIELDS,
        qd_score_offset=qd_score_offset,
    )
    save_encoder(encoder, config.encoder.name, path)
    # Written last: a run folder with a summary holds a whole search.
    write_summary(summary, path)


def free_stem(folder: Path, stem: str) -> str:
    """``stem``, or ``stem-2``, ``stem-3``, ... if files of that stem exist in
    ``folder`` (so that no search overwrites another)."""
    candidate, k = stem, 1
    while any(folder.glob(f"{candidate}.*")):
        k += 1
        candidate = f"{stem}-{k}"
    return candidate


def write_search_results(folder: str | Path, stem: str, frame) -> str:
    """Writes a search's results as ``<stem>.csv`` and ``<stem>.json`` in ``folder``
    (``RUN/search`` by default) under a stem no earlier search used; returns it."""
    folder = make_folder(folder)
    stem = free_stem(folder, stem)
    with atomic_path(folder / f"{stem}.csv") as tmp:
        frame.to_csv(tmp, index=False)
    records = frame.to_json(orient="records", indent=1)
    atomic_write_text(folder / f"{stem}.json", records)
    return stem


class SearchFileError(LfbdError, ValueError):
    """A search result under ``RUN/search`` cannot be read; the message names it."""


def read_search_results(path: str | Path, cells: int) -> pd.DataFrame | None:
    """A search's ``<stem>.csv``, its ``index`` column checked to hold cell indices of
    an archive of ``cells`` cells (whole numbers in ``[0, cells)``); None for a CSV
    without an ``index`` column (not a search of elites).

    Raises:
        SearchFileError: The file is not a readable CSV, too large, or its ``index``
            column holds something else; the message names the file.
    """
    path = Path(path)
    try:
        check_regular_file(path, MAX_TEXT_BYTES)
        frame = pd.read_csv(path)
    except (ValueError, OSError) as error:  # ParserError, UnsafeFileError too
        raise SearchFileError(
            f"{str(path)!r} is not a readable search result: {error}"
        ) from None
    if "index" not in frame:
        return None
    index = pd.to_numeric(frame["index"], errors="coerce").to_numpy(dtype=float)
    if not (
        np.isfinite(index) & (index >= 0) & (index < cells) & (index % 1 == 0)
    ).all():
        raise SearchFileError(
            f"{str(path)!r} is not a search result of this run: its index column "
            f"holds values that are not cell indices of the archive (0 to {cells - 1})."
        )
    return frame.assign(index=index.astype(np.int64))
