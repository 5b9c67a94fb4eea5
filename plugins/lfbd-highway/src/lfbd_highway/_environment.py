"""The lfbd environment of the overtaking experiment (Sec. 5 "Highway driving")."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from highway_env.vehicle.objects import Obstacle

from lfbd.envs import Environment, Rollouts, Transitions
from lfbd.trajectories import TrajectoryBatch, as_trajectory_batch
from lfbd_highway._policy import PARAM_DIM, TanhPolicy
from lfbd_highway._scene import LANE_WIDTH, LANES, MIDDLE_Y, OvertakingScene
from lfbd_highway._twin import TwinScene

__all__ = ["HighwayOvertakingEnvironment"]

Controller = Callable[[np.ndarray, int], float]
Simulator = Literal["highway-env", "twin"]
SIMULATORS = ("highway-env", "twin")


class HighwayOvertakingEnvironment(Environment):
    """Overtake a stationary obstacle on real highway-env, steering only.

    State: ``(x, y, cos h, sin h)`` of the ego vehicle, 151 states per episode (fewer
    when it crashes or leaves the road, which ends the episode). Policy: a 4-8-16-1
    tanh network, θ ∈ [-1, 1]^201, fed the normalised features
    ``((x - obstacle_x) / 50, (y - y_middle) / lane_width, cos h, sin h)``.

    Reward: ``progress + passed - crashed - off_road`` with ``progress`` the distance
    driven over the distance at constant speed, ``passed`` whether the ego vehicle
    got 10 m beyond the obstacle without crashing. Valid: passed, never crashed,
    never off the road.

    Demonstrations: human-like scripted drivers that change lane to the left
    (``upper``, smaller y, drawn on top as highway-env does) or to the right
    (``lower``), varying when the change starts, how sharp it is, whether and when
    they return to the middle lane, their reaction delay, where in the lane they keep
    and a smooth steering tremor (see
    `_driver()`); 20 per side with
    a fixed seed, each checked valid.

    Simulators: ``"highway-env"`` steps highway-env itself, one episode after the
    other; ``"twin"`` drives the whole batch at once in
    `TwinScene`, a numba re-implementation of this scene's
    arithmetic that matches highway-env's trajectories to rounding (about 1e-13 m), with
    the same episode lengths, validity and rewards. Train on the twin and re-check the
    elites in highway-env with the config key ``constraints:
    [{name: highway, simulator: highway-env}]`` (the shipped ``highway-*`` configs do).

    Args:
        demos: ``"multimodal"``, ``"upper"`` or ``"lower"``.
        n_demos_per_side: Demonstrations per side (20 in the paper).
        duration: Episode length in seconds at 10 Hz (15 s: 151 states).
        ego_speed: Constant ego speed (m/s).
        obstacle_x: Obstacle position along the road (m).
        steering_range: Largest steering angle (rad) of the action in [-1, 1].
        demo_seed: Seed of the demonstration generator.
        simulator: ``"highway-env"`` or ``"twin"`` (see above).
    """

    state_dim = 4
    param_dim = PARAM_DIM
    qd_score_offset = -2.0
    state_labels = (
        "x, along the road (m)",
        "y, across the road (m)",
        "cos heading",
        "sin heading",
    )

    def __init__(
        self,
        *,
        demos: Literal["multimodal", "upper", "lower"] = "multimodal",
        n_demos_per_side: int = 20,
        duration: float = 15.0,
        ego_speed: float = 20.0,
        obstacle_x: float = 80.0,
        steering_range: float = float(np.pi / 24),
        demo_seed: int = 0,
        simulator: Simulator = "highway-env",
    ) -> None:
        if demos not in ("multimodal", "upper", "lower"):
            raise ValueError(
                f"demos must be 'multimodal', 'upper' or 'lower', got {demos!r}."
            )
        if simulator not in SIMULATORS:
            raise ValueError(
                f"simulator must be 'highway-env' or 'twin', got {simulator!r}."
            )
        if n_demos_per_side < 1:
            raise ValueError(
                f"n_demos_per_side must be at least 1, got {n_demos_per_side}."
            )
        if duration <= 0 or ego_speed <= 0 or steering_range <= 0:
            raise ValueError("duration, ego_speed and steering_range must be positive.")
        self.demo_set = demos
        self.n_demos_per_side = int(n_demos_per_side)
        self.duration = float(duration)
        self.ego_speed = float(ego_speed)
        self.obstacle_x = float(obstacle_x)
        self.steering_range = float(steering_range)
        self.demo_seed = int(demo_seed)
        self.simulator = simulator
        self.param_bounds = np.tile([-1.0, 1.0], (PARAM_DIM, 1))
        self._scene: OvertakingScene | None = None

    # -- simulation -------------------------------------------------------------

    def _config(self) -> dict[str, Any]:
        return {
            "duration": self.duration,
            "ego_speed": self.ego_speed,
            "obstacle_x": self.obstacle_x,
            "action": {
                "type": "ContinuousAction",
                "longitudinal": False,
                "lateral": True,
                "steering_range": [-self.steering_range, self.steering_range],
            },
        }

    def twin(self) -> TwinScene:
        """The batch simulator of this scene (`TwinScene`)."""
        config = OvertakingScene.default_config()
        return TwinScene(
            lanes=LANES,
            duration=self.duration,
            frequency=float(config["policy_frequency"]),
            ego_speed=self.ego_speed,
            ego_start_x=float(config["ego_start_x"]),
            obstacle_x=self.obstacle_x,
            steering_range=self.steering_range,
            road_length=float(config["road_length"]),
        )

    def scene(self, render_mode: str | None = None) -> OvertakingScene:
        """The highway-env scene (built once, reused; a new one when rendering)."""
        if render_mode is not None:
            return OvertakingScene(config=self._config(), render_mode=render_mode)
        if self._scene is None:
            self._scene = OvertakingScene(config=self._config())
        return self._scene

    def features(self, state: np.ndarray) -> np.ndarray:
        """``(..., 4)`` normalised policy input of ``(..., 4)`` states."""
        features = np.array(state, dtype=np.float64)  # a copy; headings stay
        features[..., 0] -= self.obstacle_x
        features[..., 0] /= 50.0
        features[..., 1] -= MIDDLE_Y
        features[..., 1] /= LANE_WIDTH
        return features

    def episode(
        self, controller: Controller, scene: OvertakingScene | None = None
    ) -> tuple[np.ndarray, bool, bool]:
        """Drives one episode; returns ``(states (T, 4), crashed, off_road)``."""
        scene = scene or self.scene()
        state, _ = scene.reset(seed=0)
        states = [state]
        for step in range(round(self.duration * 10)):
            state, _, terminated, truncated, _ = scene.step(
                np.array([controller(state, step)])
            )
            states.append(state)
            if terminated or truncated:
                break
        vehicle = scene.vehicle
        return np.array(states), bool(vehicle.crashed), not bool(vehicle.on_road)

    def _score(self, states: np.ndarray, crashed: bool, off_road: bool):
        """``(reward, valid, passed)`` of one ``(T, 4)`` episode."""
        reward, valid, passed = self._scores(
            states[-1:, 0], states[:1, 0], np.array([crashed]), np.array([off_road])
        )
        return float(reward[0]), bool(valid[0]), bool(passed[0])

    def _scores(
        self,
        last_x: np.ndarray,
        first_x: np.ndarray,
        crashed: np.ndarray,
        off_road: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(n,)`` rewards, validity and whether passed, from each episode's first
        and last x and its ``(n,)`` bool crash / off-road flags."""
        progress = (last_x - first_x) / (self.ego_speed * self.duration)
        passed = (last_x > self.obstacle_x + 10.0) & ~crashed
        reward = progress + passed - crashed.astype(float) - off_road.astype(float)
        return reward, passed & ~off_road, passed

    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        """Drives ``(n, 201)`` policies one episode each (the scene is deterministic,
        so ``seeds`` is ignored)."""
        params = self.check_params(params)
        if self.simulator == "twin":
            states, lengths, crashed, off_road = self.twin().drive_policies(params)
            trajectories = _compact(states, lengths)
        else:
            episodes = [self.episode(self._network(theta)) for theta in params]
            trajectories = TrajectoryBatch.from_list([e[0] for e in episodes])
            crashed = np.array([e[1] for e in episodes], dtype=bool)
            off_road = np.array([e[2] for e in episodes], dtype=bool)
        first = trajectories.states[trajectories.offsets[:-1], 0]
        last = trajectories.states[trajectories.offsets[1:] - 1, 0]
        reward, valid, passed = self._scores(last, first, crashed, off_road)
        info = {"crashed": crashed, "passed": passed, "off_road": off_road}
        return Rollouts(trajectories, reward, valid, info)

    def transitions(
        self, params: np.ndarray, seeds: np.ndarray | None = None
    ) -> Transitions:
        """The episodes of `evaluate()`, step by step. The action of a step is the
        policy's steering command in ``[-1, 1]`` (the network sees the state only,
        so it is recomputed from the states). The reward of a step is its share of
        ``progress``, and the last step also gets ``passed - crashed - off_road``,
        so that an episode's rewards sum to its reward. An episode that crashed or
        left the road terminated; the others ran their ``duration`` (truncated)."""
        params = self.check_params(params)
        rollouts = self.evaluate(params)
        info = rollouts.info
        actions, rewards = [], []
        for i, (theta, states) in enumerate(zip(params, rollouts.states, strict=True)):
            steering = TanhPolicy(theta).steer_many(self.features(states[:-1]))
            actions.append(steering.reshape(-1, 1))
            step = np.diff(states[:, 0]) / (self.ego_speed * self.duration)
            if len(step):
                end = float(info["passed"][i]) - float(info["crashed"][i])
                step[-1] += end - float(info["off_road"][i])
            rewards.append(step.reshape(-1, 1))
        return Transitions(
            observations=rollouts.states,
            actions=TrajectoryBatch.from_list(actions),
            rewards=TrajectoryBatch.from_list(rewards),
            terminated=info["crashed"] | info["off_road"],
        )

    def passing_side(self, paths) -> np.ndarray:
        """``(n,)`` +1 where the ego passes on the upper (left) side, -1 lower.

        The side is read at each trajectory's state nearest to the obstacle along x.
        """
        batch = as_trajectory_batch(paths)
        owner = batch.trajectory_index
        gap = np.abs(batch.states[:, 0] - self.obstacle_x)
        order = np.lexsort((gap, owner))  # by trajectory, then by gap (stable)
        nearest = order[np.searchsorted(owner[order], np.arange(len(batch)))]
        return np.where(batch.states[nearest, 1] < MIDDLE_Y, 1, -1)

    def modes(self, trajectories: TrajectoryBatch) -> np.ndarray:
        """``(n,)`` ``"left"`` (upper) or ``"right"`` (lower): the side it passes on."""
        return np.where(self.passing_side(trajectories) > 0, "left", "right")

    # -- demonstrations ---------------------------------------------------------

    def _network(self, theta: np.ndarray) -> Controller:
        """The steering of the ``(201,)`` tanh-network policy ``theta``."""
        policy = TanhPolicy(theta)
        obstacle_x = self.obstacle_x
        features = np.empty(4)

        def controller(state: np.ndarray, _step: int) -> float:
            # features() for one state, in Python floats: the same operations, a
            # tenth of the time (highway-env asks once per step)
            x, y, cos_h, sin_h = state.tolist()
            features[0] = (x - obstacle_x) / 50.0
            features[1] = (y - MIDDLE_Y) / LANE_WIDTH
            features[2] = cos_h
            features[3] = sin_h
            return policy(features)

        return controller

    def _driver(
        self, rng: np.random.Generator, side: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """A human-like scripted driver changing lane toward ``side``, maybe back.

        Returns:
            Its ``(7,)`` parameters
            (`DRIVER_FIELDS`)
            and its ``(n_steps,)`` steering noise. Besides when the change starts, how
            sharp it is and whether and when it returns, drivers differ as people do: a
            reaction delay of 0 or 1 step (from 2 steps on this controller weaves; with
            3, 39 % of the drivers leave the road), a lane-keeping offset of up to ±0.4
            m from the lane centre, and a smooth steering tremor (an AR(1) process with
            a correlation time of about 1 s and a standard deviation of 2-6 % of the
            steering range). A lane-centred, noiseless driver makes the mixture fit
            spikes, leaving every policy "less likely than the demonstrations".
        """
        start = int(rng.integers(3, 18))
        gain = float(rng.uniform(0.25, 0.8))
        damping = float(rng.uniform(5.0, 10.0))
        back = int(rng.integers(55, 120)) if rng.random() < 0.5 else -1
        delay = int(rng.integers(0, 2))
        lane_offset = float(rng.uniform(-0.4, 0.4))
        row = np.array(
            [
                start,
                gain,
                damping,
                back,
                MIDDLE_Y - side * LANE_WIDTH,
                delay,
                lane_offset,
            ]
        )
        return row, _tremor(rng, round(self.duration * 10), rng.uniform(0.02, 0.06))

    @staticmethod
    def _controller(driver: np.ndarray, noise: np.ndarray) -> Controller:
        """The steering of the scripted driver with ``(7,)`` parameters ``driver``
        and ``(n_steps,)`` steering noise ``noise`` (the twin's kernel computes the
        same, operation for operation)."""
        start, gain, damping, back, target_lane, delay, lane_offset = driver
        seen: list[np.ndarray] = []

        def controller(state: np.ndarray, step: int) -> float:
            if step == 0:  # a new episode
                seen.clear()
            seen.append(state)
            observed = seen[max(step - int(delay), 0)]
            target = MIDDLE_Y
            if step >= start and (back < 0 or step < back):
                target = target_lane
            target = target + lane_offset
            action = gain * (target - observed[1]) - damping * observed[3] + noise[step]
            return float(min(max(action, -1.0), 1.0))

        return controller

    def drive_drivers(
        self, drivers: np.ndarray, noise: np.ndarray | None = None
    ) -> tuple[TrajectoryBatch, np.ndarray, np.ndarray]:
        """Drives ``(n, 7)`` scripted drivers on this environment's simulator.

        Args:
            drivers: ``(n, 7)`` driver rows
                (`DRIVER_FIELDS`).
            noise: ``(n, n_steps)`` steering noise (``None``: none).

        Returns:
            The trajectories and ``(n,)`` bool crash and off-road flags.
        """
        drivers = np.atleast_2d(np.asarray(drivers, dtype=np.float64))
        if noise is None:
            noise = np.zeros((len(drivers), round(self.duration * 10)))
        if self.simulator == "twin":
            states, lengths, crashed, off_road = self.twin().drive_drivers(
                drivers, noise
            )
            return _compact(states, lengths), crashed, off_road
        episodes = [
            self.episode(self._controller(row, tremor))
            for row, tremor in zip(drivers, noise, strict=True)
        ]
        return (
            TrajectoryBatch.from_list([e[0] for e in episodes]),
            np.array([e[1] for e in episodes], dtype=bool),
            np.array([e[2] for e in episodes], dtype=bool),
        )

    def demos(self) -> TrajectoryBatch:
        """``n_demos_per_side`` upper then lower scripted demos, 151 states each."""
        rng = np.random.default_rng(self.demo_seed)
        per_side: dict[int, list[np.ndarray]] = {1: [], -1: []}
        for side in (1, -1):
            for _ in range(100 * self.n_demos_per_side):
                if len(per_side[side]) == self.n_demos_per_side:
                    break
                row, tremor = self._driver(rng, side)
                batch, crashed, off_road = self.drive_drivers(row[None], tremor[None])
                states = batch[0]
                _, ok, _ = self._score(states, bool(crashed[0]), bool(off_road[0]))
                if ok and self.passing_side([states])[0] == side:
                    per_side[side].append(states)
            if len(per_side[side]) < self.n_demos_per_side:
                raise RuntimeError("Could not script enough valid demonstrations.")
        chosen = {
            "multimodal": per_side[1] + per_side[-1],
            "upper": per_side[1],
            "lower": per_side[-1],
        }[self.demo_set]
        return TrajectoryBatch.from_list(chosen)

    # -- pictures ---------------------------------------------------------------

    def plot_background(self, ax: Any) -> None:
        """Lane markings and the obstacle in the (x, y) plane, y pointing down."""
        from matplotlib.patches import Rectangle

        road = self.ego_speed * self.duration + 20
        for i in range(LANES + 1):
            y = (i - 0.5) * LANE_WIDTH
            style = "-" if i in (0, LANES) else "--"
            ax.plot([-10, road], [y, y], style, color="0.5", lw=0.8, zorder=1)
        length, width = Obstacle.LENGTH, Obstacle.WIDTH  # highway-env's: 2 m x 2 m
        ax.add_patch(
            Rectangle(
                (self.obstacle_x - length / 2, MIDDLE_Y - width / 2),
                length,
                width,
                color="tab:red",
                zorder=4,
            )
        )
        ax.set_xlim(-10, road)
        ax.set_ylim((LANES - 0.5) * LANE_WIDTH + 2, -0.5 * LANE_WIDTH - 2)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")

    def render_frames(self, params: np.ndarray) -> list[np.ndarray]:
        """RGB frames (``(H, W, 3)`` uint8) of one ``(201,)`` policy's episode."""
        # Off-screen pygame: no audio device, and a runtime dir so that SDL does not
        # complain on headless machines.
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
        os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.gettempdir())
        scene = self.scene(render_mode="rgb_array")
        policy = TanhPolicy(np.asarray(params, dtype=np.float64))
        frames: list[np.ndarray] = []

        def controller(state: np.ndarray, _step: int) -> float:
            frames.append(scene.render())
            return policy(self.features(state))

        self.episode(controller, scene)
        frames.append(scene.render())
        scene.close()
        return frames


def _tremor(
    rng: np.random.Generator, n_steps: int, scale: float, correlation: float = 0.9
) -> np.ndarray:
    """``(n_steps,)`` smooth steering noise: a stationary AR(1) process with standard
    deviation ``scale`` and lag-one correlation ``correlation``."""
    shocks = rng.standard_normal(n_steps) * scale
    noise = np.empty(n_steps)
    noise[0] = shocks[0]
    for step in range(1, n_steps):
        noise[step] = (
            correlation * noise[step - 1] + np.sqrt(1 - correlation**2) * (shocks[step])
        )
    return noise


def _compact(states: np.ndarray, lengths: np.ndarray) -> TrajectoryBatch:
    """The first ``lengths[i]`` rows of each ``(n, T, 4)`` episode, as a batch."""
    kept = np.arange(states.shape[1])[None, :] < lengths[:, None]
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    return TrajectoryBatch(states[kept], offsets)
