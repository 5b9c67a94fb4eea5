"""Short animations of single elites (``lfbd render``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from lfbd.runner import Run

__all__ = ["elite_by_rank", "render_elite", "write_gif"]


def elite_by_rank(run: Run, rank: int, *, valid_only: bool = False) -> dict:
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


def write_gif(frames: Sequence[np.ndarray], path: str | Path, fps: float = 10) -> Path:
    """Writes ``(H, W, 3)`` uint8 frames as a looping GIF (Pillow)."""
    from PIL import Image

    if not frames:
        raise ValueError("No frames to write.")
    images = [Image.fromarray(np.asarray(frame, dtype=np.uint8)) for frame in frames]
    path = Path(path)
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=int(1000 / fps),
        loop=0,
    )
    return path


def render_elite(
    run: Run, rank: int, path: str | Path, *, valid_only: bool = False, fps: float = 10
) -> Path:
    """Renders the ``rank``-th best elite's rollout to a GIF at ``path``."""
    elite = elite_by_rank(run, rank, valid_only=valid_only)
    frames = run.environment.render_frames(elite["solution"])
    return write_gif(frames, path, fps)
