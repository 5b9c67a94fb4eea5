"""The run folder on disk: its layout (the one place that spells its file names), the
folder itself (created, locked, read back), its files (inputs, archive, encoder,
summary, search results), checkpoints, trajectory files and the conversion of old
pickled folders. Nothing here knows `Run`: [`lfbd.load_run()`][lfbd.load_run] builds one
from `read_run_parts()`.
"""

from typing import TYPE_CHECKING

from lfbd.utils._lazy import lazy_attributes

if TYPE_CHECKING:
    from lfbd.store._archive_file import (
        EXTRA_FIELDS,
        ArchiveFileError,
        load_archive,
        save_archive,
    )
    from lfbd.store._checkpoints import (
        CheckpointError,
        latest_checkpoint,
        list_checkpoints,
        write_checkpoint,
    )
    from lfbd.store._encoder_files import (
        EncoderFileError,
        EncoderStateError,
        check_round_trip,
        load_encoder,
        save_encoder,
    )
    from lfbd.store._layout import RunLayout
    from lfbd.store._legacy import convert_pickled_run
    from lfbd.store._run_files import (
        SummaryFileError,
        is_complete,
        is_finished,
        read_summary,
    )
    from lfbd.store._run_folder import (
        NotARunFolderError,
        RunFolder,
        RunFolderBusyError,
        RunFolderError,
        read_metrics,
        read_run_parts,
    )
    from lfbd.store._trajectory_files import (
        TrajectoryFileError,
        load_demos,
        load_trajectory,
    )

__all__ = [
    "EXTRA_FIELDS",
    "ArchiveFileError",
    "CheckpointError",
    "EncoderFileError",
    "EncoderStateError",
    "NotARunFolderError",
    "RunFolder",
    "RunFolderBusyError",
    "RunFolderError",
    "RunLayout",
    "SummaryFileError",
    "TrajectoryFileError",
    "check_round_trip",
    "convert_pickled_run",
    "is_complete",
    "is_finished",
    "latest_checkpoint",
    "list_checkpoints",
    "load_archive",
    "load_demos",
    "load_encoder",
    "load_trajectory",
    "read_metrics",
    "read_run_parts",
    "read_summary",
    "save_archive",
    "save_encoder",
    "write_checkpoint",
]

__getattr__, __dir__ = lazy_attributes(
    __name__,
    {
        "EXTRA_FIELDS": "_archive_file",
        "ArchiveFileError": "_archive_file",
        "load_archive": "_archive_file",
        "save_archive": "_archive_file",
        "CheckpointError": "_checkpoints",
        "latest_checkpoint": "_checkpoints",
        "list_checkpoints": "_checkpoints",
        "write_checkpoint": "_checkpoints",
        "EncoderFileError": "_encoder_files",
        "EncoderStateError": "_encoder_files",
        "check_round_trip": "_encoder_files",
        "load_encoder": "_encoder_files",
        "save_encoder": "_encoder_files",
        "RunLayout": "_layout",
        "convert_pickled_run": "_legacy",
        "is_complete": "_run_files",
        "is_finished": "_run_files",
        "read_summary": "_run_files",
        "SummaryFileError": "_run_files",
        "RunFolder": "_run_folder",
        "RunFolderBusyError": "_run_folder",
        "RunFolderError": "_run_folder",
        "NotARunFolderError": "_run_folder",
        "read_metrics": "_run_folder",
        "read_run_parts": "_run_folder",
        "TrajectoryFileError": "_trajectory_files",
        "load_demos": "_trajectory_files",
        "load_trajectory": "_trajectory_files",
    },
)
