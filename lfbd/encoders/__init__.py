"""Encoders: projections of state trajectories onto behaviour codes.

.. autosummary::

    Encoder
    MeasureSpace
    GMMEncoderBase
    GMMTopMEncoder
    GMMTopMLikelihoodEncoder
    GMMFrequencyEncoder
    save_encoder
    load_encoder
"""

from lfbd.encoders._base import Encoder
from lfbd.encoders._frequency import GMMFrequencyEncoder
from lfbd.encoders._gmm import SENTINEL, GMMEncoderBase, bhattacharyya_matrix
from lfbd.encoders._persistence import (
    ENCODER_FILES,
    EncoderFileError,
    load_encoder,
    save_encoder,
)
from lfbd.encoders._topm import GMMTopMEncoder, GMMTopMLikelihoodEncoder, top_m_code
from lfbd.measure_space import MeasureSpace

__all__ = [
    "ENCODER_FILES",
    "SENTINEL",
    "Encoder",
    "EncoderFileError",
    "GMMEncoderBase",
    "GMMFrequencyEncoder",
    "GMMTopMEncoder",
    "GMMTopMLikelihoodEncoder",
    "MeasureSpace",
    "bhattacharyya_matrix",
    "load_encoder",
    "save_encoder",
    "top_m_code",
]
