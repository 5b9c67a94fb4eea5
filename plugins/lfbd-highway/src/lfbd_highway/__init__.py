"""lfbd-highway: the paper's overtaking experiment on highway-env, as an lfbd plugin.

Registered as the ``highway`` environment (entry-point group ``lfbd.environments``).
"""

from lfbd_highway._environment import HighwayOvertakingEnvironment
from lfbd_highway._policy import PARAM_DIM, TanhPolicy
from lfbd_highway._scene import EgoStateObservation, OvertakingScene
from lfbd_highway._twin import DRIVER_FIELDS, TwinScene

__all__ = [
    "DRIVER_FIELDS",
    "PARAM_DIM",
    "EgoStateObservation",
    "HighwayOvertakingEnvironment",
    "OvertakingScene",
    "TanhPolicy",
    "TwinScene",
]
