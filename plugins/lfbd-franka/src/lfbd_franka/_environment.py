"""The Franka experiment (Sec. 5, Fig. 8): a B-spline path on the table, followed by
the arm's tool point through inverse kinematics, around a cube."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from lfbd.envs import Environment, Rollouts, Transitions, clamped_bspline_basis
from lfbd.trajectories import TrajectoryBatch, as_trajectory_batch
from lfbd_franka._demos import human_like_demos
from lfbd_franka._scene import TABLE_TOP, FrankaScene

__all__ = ["FrankaEnvironment"]

_N_CONTROL = 5


class FrankaEnvironment(Environment):
    """The Franka Panda draws a path on the table from ``start`` to ``goal``.

    The policy is the planning experiment's clamped cubic B-spline with 5 control
    points, the first at ``start`` and the last at ``goal``; the 6 parameters in
    ``[0, 1]`` are the 3 free control points in the ``workspace`` rectangle (App.
    A.3). The tool point (between the fingertips, hand pointing down) follows the
    ``n_waypoints`` points of the curve at ``height`` above the table, by inverse
    kinematics per waypoint warm-started from the previous one. ``fidelity``
    ``kinematic`` sets the joints to the IK solution; ``dynamic`` drives them there
    by position control for ``substeps`` physics steps per waypoint.

    The state is the tool's achieved ``(x, y)``. A rollout is valid when no link
    touches the cube or the table at any waypoint, every waypoint is reached within
    ``ik_tolerance`` and the last within ``goal_tolerance`` of the goal. Reward:
    minus the path length, minus a smoothness term (summed squared turning), minus
    penalties for touching (share of waypoints) and for IK error.

    Args:
        fidelity: ``kinematic`` (fast, the default) or ``dynamic``.
        n_waypoints: Points of the curve the arm follows.
        start, goal: ``(x, y)`` on the table, metres.
        workspace: ``((x_low, x_high), (y_low, y_high))`` the unit square of the
            parameters maps onto.
        cube_center: ``(x, y)`` of the cube.
        cube_half_extents: ``(hx, hy, hz)``.
        height: Height of the tool point above the table.
        ik_tolerance, goal_tolerance: Metres.
        substeps: Physics steps per waypoint (``dynamic``).
        n_demos: Demonstrations `demos()`
            generates (the paper: 140).
        demo_seed: Their seed.
    """

    param_dim = 2 * (_N_CONTROL - 2)
    state_dim = 2
    qd_score_offset = -20.0
    state_labels = ("end effector x (m)", "end effector y (m)")

    def __init__(
        self,
        *,
        fidelity: Literal["kinematic", "dynamic"] = "kinematic",
        n_waypoints: Annotated[int, Field(ge=10)] = 100,
        start: Sequence[float] = (0.55, -0.3),
        goal: Sequence[float] = (0.55, 0.3),
        workspace: Sequence[Sequence[float]] = ((0.3, 0.8), (-0.4, 0.4)),
        cube_center: Sequence[float] = (0.55, 0.0),
        cube_half_extents: Sequence[float] = (0.06, 0.06, 0.1),
        height: Annotated[float, Field(gt=0)] = 0.08,
        ik_tolerance: Annotated[float, Field(gt=0)] = 0.01,
        goal_tolerance: Annotated[float, Field(gt=0)] = 0.02,
        substeps: Annotated[int, Field(ge=1)] = 10,
        n_demos: Annotated[int, Field(ge=2)] = 140,
        demo_seed: int = 0,
    ) -> None:
        if fidelity not in ("kinematic", "dynamic"):
            raise ValueError(
                f"fidelity must be 'kinematic' or 'dynamic', got {fidelity!r}."
            )
        self.fidelity = fidelity
        self.n_waypoints = int(n_waypoints)
        self.start = np.asarray(start, dtype=np.float64).reshape(2)
        self.goal = np.asarray(goal, dtype=np.float64).reshape(2)
        self.workspace = np.asarray(workspace, dtype=np.float64).reshape(2, 2)
        if np.any(self.workspace[:, 0] >= self.workspace[:, 1]):
            raise ValueError(f"workspace low must be < high, got {workspace}.")
        self.cube_center = np.asarray(cube_center, dtype=np.float64).reshape(2)
        self.cube_half_extents = np.asarray(
            cube_half_extents, dtype=np.float64
        ).reshape(3)
        self.height = float(height)
        self.ik_tolerance = float(ik_tolerance)
        self.goal_tolerance = float(goal_tolerance)
        self.substeps = int(substeps)
        self.n_demos = int(n_demos)
        self.demo_seed = int(demo_seed)
        self.param_bounds = np.tile([0.0, 1.0], (self.param_dim, 1))
        self._design = clamped_bspline_basis(self.n_waypoints)
        self.scene = FrankaScene(self.cube_center, self.cube_half_extents)
        self._demos: TrajectoryBatch | None = None
        self._start_angles: np.ndarray | None = None

    # -- policy ---------------------------------------------------------------

    def control_points(self, params: np.ndarray) -> np.ndarray:
        """``(n, 3, 2)`` free control points on the table."""
        params = self.check_params(params).reshape(-1, _N_CONTROL - 2, 2)
        low, high = self.workspace[:, 0], self.workspace[:, 1]
        return low + params * (high - low)

    def paths(self, params: np.ndarray) -> np.ndarray:
        """``(n, n_waypoints, 2)`` curves the tool follows."""
        free = self.control_points(params)
        n = len(free)
        control = np.concatenate(
            [np.tile(self.start, (n, 1, 1)), free, np.tile(self.goal, (n, 1, 1))],
            axis=1,
        )
        return np.einsum("tk,nkd->ntd", self._design, control)

    # -- following a path with the arm ---------------------------------------------

    def _at_start(self) -> FrankaScene:
        """The scene with the arm at rest over ``start`` (the IK from the rest pose
        to the start is solved once, to convergence, and kept)."""
        scene = self.scene
        scene.home()
        if self._start_angles is None:
            target = (*self.start, TABLE_TOP + self.height)
            self._start_angles = scene.ik(target, max_iterations=1000)
        scene.set_joints(self._start_angles)
        return scene

    def follow(self, path: np.ndarray) -> dict[str, Any]:
        """Drives the tool along one ``(T, 2)`` path; returns its achieved ``(T, 2)``
        states, IK errors ``(T,)``, which waypoints touched ``(T,)`` and the
        ``(T, 7)`` joint angles commanded at each waypoint."""
        scene = self._at_start()
        z = TABLE_TOP + self.height
        achieved = np.empty((len(path), 2))
        errors = np.empty(len(path))
        touching = np.zeros(len(path), dtype=bool)
        commanded = np.empty((len(path), 7))
        for i, (x, y) in enumerate(path):
            target = (float(x), float(y), z)
            angles = scene.ik(target)
            commanded[i] = angles
            if self.fidelity == "kinematic":
                scene.set_joints(angles)
            else:
                if i == 0:
                    scene.set_joints(angles)
                scene.drive_joints(angles, self.substeps)
            position = scene.tool_position()
            achieved[i] = position[:2]
            errors[i] = np.linalg.norm(position - target)
            touching[i] = scene.touches()
        return {
            "states": achieved,
            "errors": errors,
            "touching": touching,
            "joints": commanded,
        }

    def _score(self, paths: np.ndarray, outcomes: list[dict]) -> tuple:
        length = np.linalg.norm(np.diff(paths, axis=1), axis=2).sum(1)
        turns = np.diff(paths, 2, axis=1)
        smoothness = (turns**2).sum((1, 2)) * self.n_waypoints
        touched = np.array([o["touching"].mean() for o in outcomes])
        error = np.array([o["errors"].max() for o in outcomes])
        at_goal = np.array(
            [
                np.linalg.norm(o["states"][-1] - self.goal) <= self.goal_tolerance
                for o in outcomes
            ]
        )
        valid = (touched == 0) & (error <= self.ik_tolerance) & at_goal
        reward = -length - smoothness - 10.0 * touched - 10.0 * np.minimum(error, 1.0)
        info = {"touching_share": touched, "ik_error_max": error, "path_length": length}
        return reward, valid, info

    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        """Rolls out ``(n, 6)`` policies (deterministic: ``seeds`` is ignored)."""
        paths = self.paths(params)
        outcomes = [self.follow(path) for path in paths]
        reward, valid, info = self._score(paths, outcomes)
        states = TrajectoryBatch.from_array(np.stack([o["states"] for o in outcomes]))
        return Rollouts(states, reward, valid, info)

    def transitions(
        self, params: np.ndarray, seeds: np.ndarray | None = None
    ) -> Transitions:
        """The episodes of `evaluate()`, waypoint by waypoint. Observation ``t`` is
        the tool's achieved ``(x, y)`` at waypoint ``t`` and the 7 joint angles
        commanded there; action ``t`` the joint angles commanded for waypoint
        ``t + 1``. The reward splits the episode's: step ``t`` gets its segment's
        length, the turn at its start (the smoothness term) and waypoint ``t + 1``'s
        share of the touching penalty (step 0 also waypoint 0's); the last step also
        gets the IK-error penalty. A valid episode terminates at the goal; the
        others are truncated."""
        paths = self.paths(params)
        outcomes = [self.follow(path) for path in paths]
        _, valid, _ = self._score(paths, outcomes)
        observations, actions, rewards = [], [], []
        for path, outcome in zip(paths, outcomes, strict=True):
            joints, touching = outcome["joints"], outcome["touching"].astype(float)
            observations.append(np.hstack([outcome["states"], joints]))
            actions.append(joints[1:])
            step = -np.linalg.norm(np.diff(path, axis=0), axis=1)
            turns = (np.diff(path, 2, axis=0) ** 2).sum(1) * self.n_waypoints
            step[1:] -= turns
            step -= 10.0 * touching[1:] / len(path)
            step[0] -= 10.0 * touching[0] / len(path)
            step[-1] -= 10.0 * min(float(outcome["errors"].max()), 1.0)
            rewards.append(step[:, None])
        return Transitions(
            observations=TrajectoryBatch.from_list(observations),
            actions=TrajectoryBatch.from_list(actions),
            rewards=TrajectoryBatch.from_list(rewards),
            terminated=valid,
        )

    def validate_states(self, trajectories: TrajectoryBatch) -> np.ndarray:
        """Whether the arm can follow each ``(T_i, 2)`` path without touching
        anything, reaching every point and ending at the goal."""
        batch = as_trajectory_batch(trajectories)
        out = []
        for path in batch:
            o = self.follow(path)
            ok = not o["touching"].any() and o["errors"].max() <= self.ik_tolerance
            ok &= bool(
                np.linalg.norm(o["states"][-1] - self.goal) <= self.goal_tolerance
            )
            ok &= bool(np.linalg.norm(path[0] - self.start) <= self.goal_tolerance)
            out.append(ok)
        return np.array(out, dtype=bool)

    def modes(self, trajectories: TrajectoryBatch) -> np.ndarray:
        """``far`` or ``near``: on which side of the cube (seen from the robot) each
        path passes, at the cube's ``y`` (one pass over the batch's states)."""
        batch = as_trajectory_batch(trajectories)
        gap = np.abs(batch.states[:, 1] - self.cube_center[1])
        # Per trajectory, the state closest to the cube's y: sort by (owner, gap).
        order = np.lexsort((gap, batch.trajectory_index))
        closest = order[batch.offsets[:-1]]
        far = batch.states[closest, 0] > self.cube_center[0]
        return np.where(far, "far", "near")

    # -- demonstrations ------------------------------------------------------------

    def demos(self) -> TrajectoryBatch:
        """``n_demos`` human-like pointer paths around the cube, half on each side,
        of 240 to 726 states (seeded; computed once per environment)."""
        if self._demos is None:
            self._demos = human_like_demos(self, self.n_demos, self.demo_seed)
        return self._demos

    # -- drawing --------------------------------------------------------------------

    def plot_background(self, ax: Any) -> None:
        """The table's workspace, the cube's footprint, start and goal."""
        from matplotlib.patches import Rectangle

        (x0, x1), (y0, y1) = self.workspace
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", lw=0.8))
        hx, hy, _ = self.cube_half_extents
        cx, cy = self.cube_center
        ax.add_patch(Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color="0.35"))
        ax.plot(*self.start, "o", color="tab:green")
        ax.plot(*self.goal, "*", color="tab:red", ms=12)
        ax.set_xlim(x0 - 0.05, x1 + 0.05)
        ax.set_ylim(y0 - 0.05, y1 + 0.05)

    def render_frames(self, params: np.ndarray) -> list[np.ndarray]:
        """RGB frames of the arm following one ``(6,)`` policy (every 5th waypoint)."""
        path = self.paths(np.atleast_2d(params))[0]
        scene = self._at_start()
        frames = []
        z = TABLE_TOP + self.height
        for i, (x, y) in enumerate(path):
            scene.set_joints(scene.ik((float(x), float(y), z)))
            if i % 5 == 0 or i == len(path) - 1:
                frames.append(scene.image())
        return frames
