"""The LfBD Franka Panda experiment on PyBullet (environment ``franka``)."""

from lfbd_franka._environment import FrankaEnvironment

__all__ = ["FrankaEnvironment"]
