"""Short animations of single elites (``lfbd render``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lfbd.utils._atomic import atomic_path
from lfbd.views._run_like import RunLike


def elite_by_rank(run: RunLike, rank: int, *, valid_only: bool = False) -> dict:
    """The elite with the ``rank``-th highest objective (0 is the best).

    Raises:
        ValueError: ``rank`` is outside the archive.
    """
    data = run.archive.data()
    order = np.argsort(-data["objective"], kind="stable")
    if valid_only:
        order = order[data["valid"][order]]
    if not 0 <= rank < len(order):
        raise ValueError(
            f"--elite {rank} is out of range: the archive holds {len(order)} "
            f"{'valid ' if valid_only else ''}elites (ranks 0 to {len(order) - 1})."
        )
    return {name: arr[order[rank]] for name, arr in data.items()}


def elite_by_index(run: RunLike, index: int) -> dict:
    """The elite in archive cell ``index`` (the ``index`` column of search results).

    Raises:
        ValueError: No elite occupies that cell.
    """
    data = run.archive.data()
    rows = np.flatnonzero(data["index"] == index)
    if len(rows) == 0:
        raise ValueError(
            f"--index {index}: no elite has archive index {index} (see the 'index' "
            "column of `lfbd search` results)."
        )
    return {name: arr[rows[0]] for name, arr in data.items()}


def write_gif(frames: Sequence[np.ndarray], path: str | Path, fps: float = 10) -> Path:
    """Writes ``(H, W, 3)`` uint8 frames as a looping GIF (Pillow)."""
    from PIL import Image

    if not frames:
        raise ValueError("No frames to write.")
    images = [Image.fromarray(np.asarray(frame, dtype=np.uint8)) for frame in frames]
    path = Path(path)
    with atomic_path(path) as tmp:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=int(1000 / fps),
            loop=0,
        )
    return path


def render_elite(
    run: RunLike,
    rank: int,
    path: str | Path,
    *,
    valid_only: bool = False,
    fps: float = 10,
    index: int | None = None,
) -> Path:
    """Renders the ``rank``-th best elite's rollout (or, with ``index``, the elite
    of that archive cell) to a GIF at ``path``."""
    if index is not None:
        elite = elite_by_index(run, index)
    else:
        elite = elite_by_rank(run, rank, valid_only=valid_only)
    frames = run.environment.render_frames(elite["solution"])
    return write_gif(frames, path, fps)
