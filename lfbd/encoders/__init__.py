"""Encoders: projections of state trajectories onto behaviour codes.

.. autosummary::

    Encoder
    MeasureSpace
    GMMEncoderBase
    GMMTopMEncoder
    GMMTopMLikelihoodEncoder
    GMMFrequencyEncoder
"""

from lfbd.encoders._base import Encoder, MeasureSpace
from lfbd.encoders._frequency import GMMFrequencyEncoder
from lfbd.encoders._gmm import SENTINEL, GMMEncoderBase, bhattacharyya_matrix
from lfbd.encoders._topm import GMMTopMEncoder, GMMTopMLikelihoodEncoder, top_m_code

__all__ = [
    "SENTINEL",
    "Encoder",
    "GMMEncoderBase",
    "GMMFrequencyEncoder",
    "GMMTopMEncoder",
    "GMMTopMLikelihoodEncoder",
    "MeasureSpace",
    "bhattacharyya_matrix",
    "top_m_code",
]
