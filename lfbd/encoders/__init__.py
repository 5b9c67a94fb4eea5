"""Encoders: projections of state trajectories onto behaviour codes.

- [`Encoder`][lfbd.encoders.Encoder]: Projects state trajectories onto codes (behaviour
  descriptors).
- [`MeasureSpace`][lfbd.encoders.MeasureSpace]: What an archive factory needs to know
  about an encoder's codes.
- [`GMMEncoderBase`][lfbd.encoders.GMMEncoderBase]: Fits the mixture and computes
  batched per-state assignments and densities.
- [`GMMTopMEncoder`][lfbd.encoders.GMMTopMEncoder]: Code = the ``m`` most frequently
  assigned mixture components (Alg. 1).
- [`GMMTopMLikelihoodEncoder`][lfbd.encoders.GMMTopMLikelihoodEncoder]: Top-m code plus
  one dimension for the trajectory's average likelihood.
- [`GMMFrequencyEncoder`][lfbd.encoders.GMMFrequencyEncoder]: Code = fraction of the
  trajectory's states assigned to each of the K components.
- [`save_encoder`][lfbd.encoders.save_encoder]: Writes a fitted encoder as
  ``encoder.json`` and ``encoder.npz`` in ``folder``.
- [`load_encoder`][lfbd.encoders.load_encoder]: Reads an encoder written by
  `save_encoder`.
"""

from lfbd.encoders._base import Encoder
from lfbd.encoders._frequency import GMMFrequencyEncoder
from lfbd.encoders._gmm import SENTINEL, GMMEncoderBase, bhattacharyya_matrix
from lfbd.encoders._persistence import (
    ENCODER_FILES,
    EncoderFileError,
    EncoderStateError,
    check_round_trip,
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
    "EncoderStateError",
    "GMMEncoderBase",
    "GMMFrequencyEncoder",
    "GMMTopMEncoder",
    "GMMTopMLikelihoodEncoder",
    "MeasureSpace",
    "bhattacharyya_matrix",
    "check_round_trip",
    "load_encoder",
    "save_encoder",
    "top_m_code",
]
