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

An encoder is saved into a run folder (JSON and ``.npz``, no pickle) by
[`lfbd.store.save_encoder()`][lfbd.store.save_encoder].
"""

from lfbd.encoders._base import Encoder
from lfbd.encoders._frequency import GMMFrequencyEncoder
from lfbd.encoders._gmm import SENTINEL, GMMEncoderBase, bhattacharyya_matrix
from lfbd.encoders._topm import GMMTopMEncoder, GMMTopMLikelihoodEncoder, top_m_code
from lfbd.measure_space import MeasureSpace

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
