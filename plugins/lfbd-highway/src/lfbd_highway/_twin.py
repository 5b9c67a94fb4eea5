"""The overtaking scene for whole batches: highway-env's arithmetic in numba.

Everything an episode of `OvertakingScene` computes, in
the same order and with the same floating-point operations, so that a trajectory driven
here matches highway-env's to rounding (see the plugin's equivalence test and
benchmark):

- the ego vehicle's update is ``highway_env.vehicle.kinematics.Vehicle.step``:
  ``beta = arctan(tan(delta) / 2)``, position += speed·(cos, sin)(heading + beta)·dt,
  heading += speed·sin(beta) / (LENGTH / 2)·dt, constant speed (the action is
  steering only), one simulation step per action (both frequencies 10 Hz);
- the action is ``ContinuousAction(longitudinal=False, lateral=True)``: clipped to
  [-1, 1], mapped linearly onto the steering range;
- the collision test is ``RoadObject.handle_collisions`` against the obstacle: the
  bounding-circle pre-check, then ``utils.are_polygons_intersecting`` (separating
  axes of the two rotated rectangles, with the vehicle's displacement over one step),
  including the "will intersect" impact that pushes the vehicle out of the obstacle
  on the next step and marks it crashed;
- on/off road is ``RoadObject.on_road`` on the lane ``get_closest_lane_index`` picks;
- an episode ends when the vehicle crashed or left the road, or when the
  environment's clock (``time += 1 / policy_frequency``) reaches the duration.

The policies run inside the same kernel: the tanh network of
`TanhPolicy` or the scripted, human-like lane-change driver
of the demonstrations (reaction delay, lane-keeping offset, steering noise given as an
array so that both simulators drive the same noise). Episodes are independent and
run in parallel (``numba.prange``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from highway_env.road.lane import AbstractLane
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Obstacle

from lfbd_highway._policy import PARAM_DIM, WIDEST, network_action

__all__ = ["DRIVER_FIELDS", "TwinScene"]

#: Columns of a scripted driver row: the step its lane change starts, the lateral
#: gain, the heading damping, the step it returns to the middle lane (-1: never),
#: the y of its target lane, its reaction delay (steps: it steers on the state it saw
#: that many steps ago) and its lane-keeping offset (m, added to every target y).
DRIVER_FIELDS = (
    "start",
    "gain",
    "damping",
    "back",
    "target_y",
    "delay",
    "lane_offset",
)

_POLICY, _DRIVER = 0, 1


@dataclass(frozen=True)
class TwinScene:
    """The scene's numbers, as `OvertakingScene` builds
    it.

    Vehicle and obstacle sizes and the lane geometry are read from highway-env's
    own classes, so the twin follows them if they change.

    Attributes:
        lanes: Number of straight lanes, lane ``i`` centred at ``y = i·lane_width``.
        duration: Episode length (s).
        frequency: Simulation and policy frequency (Hz), one step per action.
        ego_speed: Constant ego speed (m/s).
        ego_start_x: Ego start along the middle lane (m).
        obstacle_x: Obstacle position along the middle lane (m).
        steering_range: Largest steering angle (rad).
        road_length: Length of the lanes (m).
    """

    lanes: int
    duration: float
    frequency: float
    ego_speed: float
    ego_start_x: float
    obstacle_x: float
    steering_range: float
    road_length: float

    @property
    def n_steps(self) -> int:
        """Largest number of actions in an episode (the driving loop's bound)."""
        return round(self.duration * self.frequency)

    def _numbers(self) -> np.ndarray:
        """``(16,)`` the scalars the kernels read, in their order."""
        lane_width = float(AbstractLane.DEFAULT_WIDTH)
        return np.array(
            [
                self.lanes,
                lane_width,
                self.road_length,
                AbstractLane.VEHICLE_LENGTH,
                self.duration,
                1 / self.frequency,
                self.ego_speed,
                self.ego_start_x,
                lane_width * (self.lanes // 2),  # the middle lane's y
                self.obstacle_x,
                self.steering_range,
                Vehicle.LENGTH,
                Vehicle.WIDTH,
                Obstacle.LENGTH,
                Obstacle.WIDTH,
                self.n_steps,
            ],
            dtype=np.float64,
        )

    def drive_policies(
        self, params: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Drives ``(n, 201)`` tanh-network policies one episode each.

        Returns:
            ``states`` ``(n, n_steps + 1, 4)`` of ``(x, y, cos h, sin h)`` (rows past
            an episode's end are NaN), ``lengths`` ``(n,)`` int64 states per
            episode, ``crashed`` and ``off_road`` ``(n,)`` bool.
        """
        params = np.ascontiguousarray(params, dtype=np.float64)
        if params.ndim != 2 or params.shape[1] != PARAM_DIM:
            raise ValueError(
                f"params has shape {params.shape}; expected (n, {PARAM_DIM})."
            )
        # The kernel reads the drivers' inputs only for drivers: empty here.
        unused = np.empty((0, 0))
        return self._drive(_POLICY, params, unused, unused)

    def drive_drivers(
        self, drivers: np.ndarray, noise: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Drives ``(n, 7)`` scripted drivers (columns
        `DRIVER_FIELDS`).

        Args:
            drivers: ``(n, 7)`` driver rows.
            noise: ``(n, n_steps)`` steering noise added to each driver's action at
                each step before clipping (``None``: none).

        Returns:
            As `drive_policies()`.
        """
        drivers = np.ascontiguousarray(drivers, dtype=np.float64)
        if drivers.ndim != 2 or drivers.shape[1] != len(DRIVER_FIELDS):
            raise ValueError(
                f"drivers has shape {drivers.shape}; expected "
                f"(n, {len(DRIVER_FIELDS)})."
            )
        n = len(drivers)
        if noise is None:
            noise = np.zeros((n, self.n_steps))
        noise = np.ascontiguousarray(noise, dtype=np.float64)
        if noise.shape != (n, self.n_steps):
            raise ValueError(
                f"noise has shape {noise.shape}; expected ({n}, {self.n_steps})."
            )
        return self._drive(_DRIVER, np.empty((n, 0)), drivers, noise)

    def _drive(
        self, kind: int, params: np.ndarray, drivers: np.ndarray, noise: np.ndarray
    ):
        n = len(params)
        states = np.full((n, self.n_steps + 1, 4), np.nan)
        lengths = np.zeros(n, dtype=np.int64)
        flags = np.zeros((n, 2), dtype=np.bool_)
        _drive_kernel(
            kind, params, drivers, noise, self._numbers(), states, lengths, flags
        )
        return states, lengths, flags[:, 0].copy(), flags[:, 1].copy()


# -- kernels ------------------------------------------------------------------------
# Each line below names the highway-env code it mirrors; keep the operation order.


@numba.njit(cache=True, inline="always")
def _wrap_to_pi(x: float) -> float:  # pragma: no cover - compiled
    # utils.wrap_to_pi
    return ((x + np.pi) % (2 * np.pi)) - np.pi


@numba.njit(cache=True)
def _polygon(x, y, heading, length, width, out):  # pragma: no cover - compiled
    # RoadObject.polygon: corners (-L/2, -W/2), (-L/2, W/2), (L/2, W/2), (L/2, -W/2)
    # rotated by the heading, moved to the position, the first repeated at the end.
    c, s = math.cos(heading), math.sin(heading)
    half_l, half_w = length / 2, width / 2
    corners = (
        (-half_l, -half_w),
        (-half_l, half_w),
        (half_l, half_w),
        (half_l, -half_w),
    )
    for k in range(4):
        px, py = corners[k]
        out[k, 0] = c * px + -s * py + x
        out[k, 1] = s * px + c * py + y
    out[4, 0] = out[0, 0]
    out[4, 1] = out[0, 1]


@numba.njit(cache=True)
def _project(polygon, nx, ny):  # pragma: no cover - compiled
    # utils.project_polygon
    low = high = polygon[0, 0] * nx + polygon[0, 1] * ny
    for k in range(1, 5):
        p = polygon[k, 0] * nx + polygon[k, 1] * ny
        if p < low:
            low = p
        if p > high:
            high = p
    return low, high


@numba.njit(cache=True, inline="always")
def _interval_distance(min_a, max_a, min_b, max_b):  # pragma: no cover - compiled
    # utils.interval_distance
    return min_b - max_a if min_a < min_b else min_a - max_b


@numba.njit(cache=True)
def _polygons_intersecting(a, b, dax, day):  # pragma: no cover - compiled
    # utils.are_polygons_intersecting, b standing still: returns (intersecting,
    # will_intersect, translation x, translation y).
    intersecting = True
    will_intersect = True
    min_distance = np.inf
    axis_x = axis_y = 0.0
    for polygon in (a, b):
        for k in range(4):
            nx = -polygon[k + 1, 1] + polygon[k, 1]
            ny = polygon[k + 1, 0] - polygon[k, 0]
            norm = math.sqrt(nx * nx + ny * ny)
            nx /= norm
            ny /= norm
            min_a, max_a = _project(a, nx, ny)
            min_b, max_b = _project(b, nx, ny)
            if _interval_distance(min_a, max_a, min_b, max_b) > 0:
                intersecting = False
            velocity_projection = nx * dax + ny * day
            if velocity_projection < 0:
                min_a += velocity_projection
            else:
                max_a += velocity_projection
            distance = _interval_distance(min_a, max_a, min_b, max_b)
            if distance > 0:
                will_intersect = False
            if not intersecting and not will_intersect:
                return False, False, 0.0, 0.0
            if abs(distance) < min_distance:
                min_distance = abs(distance)
                # centre difference of the two polygons (first four corners)
                dx = (a[0, 0] + a[1, 0] + a[2, 0] + a[3, 0]) / 4 - (
                    b[0, 0] + b[1, 0] + b[2, 0] + b[3, 0]
                ) / 4
                dy = (a[0, 1] + a[1, 1] + a[2, 1] + a[3, 1]) / 4 - (
                    b[0, 1] + b[1, 1] + b[2, 1] + b[3, 1]
                ) / 4
                if dx * nx + dy * ny > 0:
                    axis_x, axis_y = nx, ny
                else:
                    axis_x, axis_y = -nx, -ny
    if will_intersect:
        return intersecting, True, min_distance * axis_x, min_distance * axis_y
    return intersecting, False, 0.0, 0.0


@numba.njit(cache=True)
def _on_road(x, y, heading, numbers):  # pragma: no cover - compiled
    # RoadNetwork.get_closest_lane_index (distance_with_heading over the straight
    # lanes, first minimum), then AbstractLane.on_lane on that lane.
    lanes, lane_width, road_length, vehicle_length = (
        int(numbers[0]),
        numbers[1],
        numbers[2],
        numbers[3],
    )
    angle = abs(_wrap_to_pi(heading - 0.0))
    best, best_lateral = np.inf, 0.0
    for i in range(lanes):
        lateral = y - i * lane_width
        distance = abs(lateral) + max(x - road_length, 0) + max(0 - x, 0) + 1.0 * angle
        if distance < best:
            best, best_lateral = distance, lateral
    return (
        abs(best_lateral) <= lane_width / 2 + 0
        and -vehicle_length <= x < road_length + vehicle_length
    )


@numba.njit(parallel=True, cache=True, nogil=True)
def _drive_kernel(
    kind, params, drivers, noise, numbers, states, lengths, flags
):  # pragma: no cover - compiled
    lane_width = numbers[1]
    duration, dt, speed = numbers[4], numbers[5], numbers[6]
    start_x, middle_y, obstacle_x = numbers[7], numbers[8], numbers[9]
    steering_range = numbers[10]
    ego_length, ego_width = numbers[11], numbers[12]
    obstacle_length, obstacle_width = numbers[13], numbers[14]
    n_steps = int(numbers[15])
    # RoadObject.diagonal of each, for the bounding-circle pre-check
    radii = (
        math.sqrt(ego_length**2 + ego_width**2)
        + math.sqrt(obstacle_length**2 + obstacle_width**2)
    ) / 2
    for e in numba.prange(len(params)):
        theta = params[e]
        h = np.empty(WIDEST)
        z = np.empty(WIDEST)
        features = np.empty(4)
        ego = np.empty((5, 2))
        obstacle = np.empty((5, 2))
        _polygon(obstacle_x, middle_y, 0.0, obstacle_length, obstacle_width, obstacle)
        x, y, heading = start_x, middle_y, 0.0
        crashed = False
        impact = False
        impact_x = impact_y = 0.0
        time = 0.0
        t = 0
        off_road = not _on_road(x, y, heading, numbers)
        states[e, 0, 0] = x
        states[e, 0, 1] = y
        states[e, 0, 2] = math.cos(heading)
        states[e, 0, 3] = math.sin(heading)
        for step in range(n_steps):
            # the policy acts on the last observation
            if kind == _POLICY:
                features[0] = (x - obstacle_x) / 50.0
                features[1] = (y - middle_y) / lane_width
                features[2] = states[e, t, 2]
                features[3] = states[e, t, 3]
                action = network_action(theta, features, h, z)
            else:
                # the scripted driver (HighwayOvertakingEnvironment._controller)
                driver = drivers[e]
                target = middle_y
                back = driver[3]
                if step >= driver[0] and (back < 0 or step < back):
                    target = driver[4]
                target = target + driver[6]
                seen = max(t - int(driver[5]), 0)
                action = (
                    driver[1] * (target - states[e, seen, 1])
                    - driver[2] * states[e, seen, 3]
                    + noise[e, step]
                )
                action = min(max(action, -1.0), 1.0)
            # AbstractEnv.step: time += 1 / policy_frequency
            time += dt
            # ContinuousAction.get_action: clip, lmap onto the steering range
            action = min(max(action, -1.0), 1.0)
            steering = -steering_range + (action - -1) * (
                steering_range - -steering_range
            ) / (1 - -1)
            # Vehicle.step (clip_actions changes nothing: not crashed, speed in range)
            beta = math.atan(1 / 2 * math.tan(steering))
            x += speed * math.cos(heading + beta) * dt
            y += speed * math.sin(heading + beta) * dt
            if impact:
                x += impact_x
                y += impact_y
                crashed = True
                impact = False
            heading += speed * math.sin(beta) / (ego_length / 2) * dt
            # Road.step: the vehicle's collisions with the obstacle
            gap_x, gap_y = obstacle_x - x, middle_y - y
            if not math.sqrt(gap_x * gap_x + gap_y * gap_y) > radii + speed * dt:
                _polygon(x, y, heading, ego_length, ego_width, ego)
                hit, will_hit, push_x, push_y = _polygons_intersecting(
                    ego,
                    obstacle,
                    speed * math.cos(heading) * dt,
                    speed * math.sin(heading) * dt,
                )
                if will_hit:
                    impact, impact_x, impact_y = True, push_x, push_y
                if hit:
                    crashed = True
            # EgoStateObservation.observe
            t += 1
            states[e, t, 0] = x
            states[e, t, 1] = y
            states[e, t, 2] = math.cos(heading)
            states[e, t, 3] = math.sin(heading)
            off_road = not _on_road(x, y, heading, numbers)
            if crashed or off_road or time >= duration:
                break
        lengths[e] = t + 1
        flags[e, 0] = crashed
        flags[e, 1] = off_road
