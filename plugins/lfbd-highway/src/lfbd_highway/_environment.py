"""The lfbd environment of the overtaking experiment (Sec. 5 "Highway driving")."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from lfbd.envs import Environment, Rollouts
from lfbd.trajectories import TrajectoryBatch, as_trajectory_batch
from lfbd_highway._policy import PARAM_DIM, TanhPolicy
from lfbd_highway._scene import LANE_WIDTH, LANES, MIDDLE_Y, OvertakingScene

__all__ = ["HighwayOvertakingEnvironment"]

Controller = Callable[[np.ndarray, int], float]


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

    Demonstrations: scripted drivers that change lane to the left (``upper``, smaller
    y, drawn on top as highway-env does) or to the right (``lower``), varying when
    the change starts, how sharp it is, and whether and when they return to the
    middle lane; 20 per side with a fixed seed, each checked valid.

    Args:
        demos: ``"multimodal"``, ``"upper"`` or ``"lower"``.
        n_demos_per_side: Demonstrations per side (20 in the paper).
        duration: Episode length in seconds at 10 Hz (15 s: 151 states).
        ego_speed: Constant ego speed (m/s).
        obstacle_x: Obstacle position along the road (m).
        steering_range: Largest steering angle (rad) of the action in [-1, 1].
        demo_seed: Seed of the demonstration generator.
    """

    state_dim = 4
    param_dim = PARAM_DIM
    qd_score_offset = -2.0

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
    ) -> None:
        if demos not in ("multimodal", "upper", "lower"):
            raise ValueError(
                f"demos must be 'multimodal', 'upper' or 'lower', got {demos!r}."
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

    def scene(self, render_mode: str | None = None) -> OvertakingScene:
        """The highway-env scene (built once, reused; a new one when rendering)."""
        if render_mode is not None:
            return OvertakingScene(config=self._config(), render_mode=render_mode)
        if self._scene is None:
            self._scene = OvertakingScene(config=self._config())
        return self._scene

    def features(self, state: np.ndarray) -> np.ndarray:
        """``(4,)`` normalised policy input of one ``(4,)`` state."""
        return np.array(
            [
                (state[0] - self.obstacle_x) / 50.0,
                (state[1] - MIDDLE_Y) / LANE_WIDTH,
                state[2],
                state[3],
            ]
        )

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
        progress = (states[-1, 0] - states[0, 0]) / (self.ego_speed * self.duration)
        passed = (states[-1, 0] > self.obstacle_x + 10.0) and not crashed
        reward = progress + float(passed) - float(crashed) - float(off_road)
        return reward, passed and not crashed and not off_road, passed

    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        """Drives ``(n, 201)`` policies one episode each (the scene is deterministic,
        so ``seeds`` is ignored)."""
        params = self.check_params(params)
        trajectories, rewards, valid, crashed, passed = [], [], [], [], []
        for theta in params:
            policy = TanhPolicy(theta)
            states, crash, off_road = self.episode(
                lambda state, _step, policy=policy: policy(self.features(state))
            )
            reward, ok, pass_ = self._score(states, crash, off_road)
            trajectories.append(states)
            rewards.append(reward)
            valid.append(ok)
            crashed.append(crash)
            passed.append(pass_)
        return Rollouts(
            TrajectoryBatch.from_list(trajectories),
            np.array(rewards),
            np.array(valid, dtype=bool),
            {"crashed": np.array(crashed), "passed": np.array(passed)},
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

    def _driver(self, rng: np.random.Generator, side: int) -> Controller:
        """A scripted driver: lane change toward ``side``, maybe back later."""
        start = int(rng.integers(3, 18))
        gain = float(rng.uniform(0.25, 0.8))
        damping = float(rng.uniform(5.0, 10.0))
        back = int(rng.integers(55, 120)) if rng.random() < 0.5 else None
        target_lane = MIDDLE_Y - side * LANE_WIDTH

        def controller(state: np.ndarray, step: int) -> float:
            target = MIDDLE_Y
            if step >= start and (back is None or step < back):
                target = target_lane
            return float(
                np.clip(gain * (target - state[1]) - damping * state[3], -1, 1)
            )

        return controller

    def demos(self) -> TrajectoryBatch:
        """``n_demos_per_side`` upper then lower scripted demos, 151 states each."""
        rng = np.random.default_rng(self.demo_seed)
        per_side: dict[int, list[np.ndarray]] = {1: [], -1: []}
        for side in (1, -1):
            for _ in range(100 * self.n_demos_per_side):
                if len(per_side[side]) == self.n_demos_per_side:
                    break
                states, crashed, off_road = self.episode(self._driver(rng, side))
                _, ok, _ = self._score(states, crashed, off_road)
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

        length = self.ego_speed * self.duration + 20
        for i in range(LANES + 1):
            y = (i - 0.5) * LANE_WIDTH
            style = "-" if i in (0, LANES) else "--"
            ax.plot([-10, length], [y, y], style, color="0.5", lw=0.8, zorder=1)
        ax.add_patch(
            Rectangle(
                (self.obstacle_x - 2.5, MIDDLE_Y - 1.0),
                5.0,
                2.0,
                color="tab:red",
                zorder=4,
            )
        )
        ax.set_xlim(-10, length)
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
