"""The overtaking scene as a highway-env environment.

A straight three-lane road; the ego vehicle starts in the middle lane at constant
speed, a stationary obstacle stands in the middle lane ahead. The only action is
continuous steering (``ContinuousAction(longitudinal=False, lateral=True)``). The
observation is the ego state read directly from the vehicle, ``(x, y, cos h, sin h)``:
highway-env's default Kinematics observation builds a pandas frame every step and
would cost several times the rest of the simulation.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.observation import ObservationType
from highway_env.road.lane import StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.graphics import VehicleGraphics
from highway_env.vehicle.objects import Obstacle

__all__ = ["EgoStateObservation", "OvertakingScene"]

LANES = 3
LANE_WIDTH = StraightLane.DEFAULT_WIDTH  # 4 m
MIDDLE_Y = LANE_WIDTH * (LANES // 2)  # centre line of the middle lane


class EgoStateObservation(ObservationType):
    """``(x, y, cos h, sin h)`` of the ego vehicle, read from the vehicle itself."""

    def space(self) -> spaces.Space:
        return spaces.Box(-np.inf, np.inf, shape=(4,), dtype=np.float64)

    def observe(self) -> np.ndarray:
        vehicle = self.observer_vehicle
        x, y = vehicle.position.tolist()
        heading = float(vehicle.heading)
        return np.array([x, y, math.cos(heading), math.sin(heading)])


class OvertakingScene(AbstractEnv):
    """Pass a stationary obstacle in the middle lane of a straight three-lane road.

    Config keys besides highway-env's own: ``ego_speed`` (m/s), ``ego_start_x`` and
    ``obstacle_x`` (m), ``duration`` (s) and ``steering_range`` (rad). Episodes end
    when the ego vehicle crashes or leaves the road.
    """

    @classmethod
    def default_config(cls) -> dict:
        config = super().default_config()
        config.update(
            {
                "action": {
                    "type": "ContinuousAction",
                    "longitudinal": False,
                    "lateral": True,
                    "steering_range": [-np.pi / 24, np.pi / 24],
                },
                "simulation_frequency": 10,
                "policy_frequency": 10,
                "duration": 15.0,
                "ego_speed": 20.0,
                "ego_start_x": 0.0,
                "obstacle_x": 80.0,
                "road_length": 1000.0,
                "screen_width": 900,
                "screen_height": 150,
                "centering_position": [0.3, 0.5],
                "scaling": 4.0,
            }
        )
        return config

    def define_spaces(self) -> None:
        super().define_spaces()
        self.observation_type = EgoStateObservation(self)
        self.observation_space = self.observation_type.space()

    def _reset(self) -> None:
        network = RoadNetwork.straight_road_network(
            LANES,
            length=self.config["road_length"],
            speed_limit=self.config["ego_speed"],
        )
        self.road = Road(
            network=network,
            np_random=self.np_random,
            record_history=self.config["show_trajectories"],
        )
        lane = self.road.network.get_lane(("0", "1", LANES // 2))
        ego = self.action_type.vehicle_class(
            self.road,
            lane.position(self.config["ego_start_x"], 0.0),
            heading=lane.heading_at(self.config["ego_start_x"]),
            speed=self.config["ego_speed"],
        )
        # highway-env draws a plain kinematic vehicle in the obstacle's yellow: the
        # ego car gets highway-env's own ego green (the obstacle turns red on a crash).
        ego.color = VehicleGraphics.EGO_COLOR
        self.road.vehicles.append(ego)
        self.controlled_vehicles = [ego]
        self.road.objects.append(
            Obstacle(self.road, lane.position(self.config["obstacle_x"], 0.0))
        )

    def _reward(self, action) -> float:
        return 0.0  # lfbd scores whole episodes itself

    def _is_terminated(self) -> bool:
        return bool(self.vehicle.crashed or not self.vehicle.on_road)

    def _is_truncated(self) -> bool:
        return self.time >= self.config["duration"]
