"""2-D path planning around circular obstacles with a clamped B-spline policy (Sec. 5).

The policy is a clamped cubic B-spline with five control points; the first is the
start and the last the goal, so the policy parameters are the three free control
points, θ ∈ R^6 in [-5, 5] (``param_space: coordinates``), or θ ∈ [0, 1]^6 mapped onto
the workspace rectangle (``param_space: unit``, as the Franka experiment's, App. A.3,
so that an archive trained here can be re-simulated on the arm, App. A.6). A rollout
samples the curve at ``n_states`` evenly spaced parameter values, so the whole batch
is one matrix product with a fixed B-spline design matrix (scipy).

Task reward: ``-(path length) - collision_penalty * (fraction of path segments that
hit an obstacle or leave the workspace)``. A path is *valid* when no segment hits an
obstacle and every state lies in the workspace.

Demonstrations are cubic Bézier curves from start to goal that pass above
(``upper``), below (``lower``) or both (``multimodal``) of the central obstacle,
drawn with a fixed seed. "Above" is the left of the direction from start to goal
(``+y`` for the default start and goal); ``side_names`` renames the two sides.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from scipy.interpolate import BSpline
from scipy.special import comb

from lfbd.envs._base import Environment, Rollouts, Transitions
from lfbd.envs._planning_kernels import score_paths
from lfbd.trajectories import TrajectoryBatch, as_trajectory_batch, resample
from lfbd.utils._memory import check_allocation

#: The central obstacle, ``(centre_x, centre_y, radius)``.
DEFAULT_OBSTACLES: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 1.5),)
#: The obstacle added by the ``planning-second-obstacle`` variant (post-hoc search).
SECOND_OBSTACLE: tuple[float, float, float] = (2.0, 1.8, 0.8)

_DEGREE = 3
_N_CONTROL = 5


def clamped_bspline_basis(n_states: int) -> np.ndarray:
    """``(n_states, 5)`` basis of a clamped cubic B-spline with 5 control points:
    ``basis @ control`` gives the curve's ``n_states`` points, the first and last
    control points being its ends (the planning and Franka policies)."""
    inner = np.linspace(0.0, 1.0, _N_CONTROL - _DEGREE + 1)
    knots = np.concatenate([[0.0] * _DEGREE, inner, [1.0] * _DEGREE])
    u = np.linspace(0.0, 1.0, n_states)
    return BSpline.design_matrix(u, knots, _DEGREE).toarray()


def _bezier(control: np.ndarray, n_states: int) -> np.ndarray:
    """``(n_states, 2)`` points of the Bézier curve with ``(k, 2)`` control points."""
    degree = len(control) - 1
    t = np.linspace(0.0, 1.0, n_states)[:, None]
    i = np.arange(degree + 1)[None, :]
    basis = comb(degree, i) * t**i * (1.0 - t) ** (degree - i)
    return basis @ control


class PlanningEnvironment(Environment):
    """2-D path planning from ``start`` to ``goal`` around circular obstacles.

    Args:
        demos: Which demonstrations [`demos()`][lfbd.envs.PlanningEnvironment.demos]
            returns: ``"multimodal"`` (both sides), ``"upper"`` or ``"lower"``.
        n_demos_per_side: Demonstrations on each side of the obstacle (14 in the
            paper, so 28 multimodal).
        n_states: States per trajectory (50 in the paper).
        start: ``(x, y)`` of the start, the spline's first control point.
        goal: ``(x, y)`` of the goal, the spline's last control point.
        obstacles: Circles ``(centre_x, centre_y, radius)``.
        workspace: ``((x_low, x_high), (y_low, y_high))``; leaving it is invalid.
        param_space: ``coordinates``: the parameters are the free control points'
            coordinates, each in ``param_range``; ``unit``: each in ``[0, 1]``,
            mapped onto the workspace (``x`` onto its ``x`` range, ``y`` onto its
            ``y`` range).
        param_range: ``(low, high)`` bound of every policy parameter
            (``coordinates`` only; default ``(-5, 5)``).
        side_names: Mode labels of paths passing left / right of the first
            obstacle, seen from the start towards the goal.
        collision_penalty: Reward penalty for a fully colliding path.
        demo_seed: Seed of the demonstration generator.
    """

    state_dim = 2
    qd_score_offset = -100.0
    # The paper's toy map has no physical scale: its own length unit.
    state_labels = ("x (map units)", "y (map units)")

    def __init__(
        self,
        *,
        demos: Literal["multimodal", "upper", "lower"] = "multimodal",
        n_demos_per_side: int = 14,
        n_states: int = 50,
        start: Sequence[float] = (-4.0, 0.0),
        goal: Sequence[float] = (4.0, 0.0),
        obstacles: Sequence[Sequence[float]] = DEFAULT_OBSTACLES,
        workspace: Sequence[Sequence[float]] = ((-5.0, 5.0), (-5.0, 5.0)),
        param_space: Literal["coordinates", "unit"] = "coordinates",
        param_range: Sequence[float] | None = None,
        side_names: Sequence[str] = ("above", "below"),
        collision_penalty: float = 10.0,
        demo_seed: int = 0,
    ) -> None:
        if demos not in ("multimodal", "upper", "lower"):
            raise ValueError(
                f"demos must be 'multimodal', 'upper' or 'lower', got {demos!r}."
            )
        if n_states < 2:
            raise ValueError(f"n_states must be at least 2, got {n_states}.")
        # The spline basis, (n_states, 5), and one demonstration at a time.
        check_allocation(8 * 7 * n_states, f"n_states = {n_states}: its curves")
        if n_demos_per_side < 1:
            raise ValueError(
                f"n_demos_per_side must be at least 1, got {n_demos_per_side}."
            )
        self.demo_set = demos
        self.n_demos_per_side = int(n_demos_per_side)
        self.n_states = int(n_states)
        self.start = np.asarray(start, dtype=np.float64).reshape(2)
        self.goal = np.asarray(goal, dtype=np.float64).reshape(2)
        self.obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3)
        if np.any(self.obstacles[:, 2] <= 0):
            raise ValueError("Every obstacle radius must be positive.")
        self.workspace = np.asarray(workspace, dtype=np.float64).reshape(2, 2)
        if np.any(self.workspace[:, 0] >= self.workspace[:, 1]):
            raise ValueError(f"workspace low must be < high, got {workspace}.")
        if param_space not in ("coordinates", "unit"):
            raise ValueError(
                f"param_space must be 'coordinates' or 'unit', got {param_space!r}."
            )
        if param_space == "unit" and param_range is not None:
            raise ValueError(
                "param_range applies to param_space 'coordinates'; with 'unit' every "
                "parameter is in [0, 1]."
            )
        low, high = (float(v) for v in (param_range or (-5.0, 5.0)))
        if param_space == "unit":
            low, high = 0.0, 1.0
        if low >= high:
            raise ValueError(f"param_range low must be < high, got {param_range}.")
        if len(side_names) != 2 or len(set(side_names)) != 2:
            raise ValueError(
                f"side_names must be two different labels, got {list(side_names)}."
            )
        self.param_space = param_space
        self.side_names = (str(side_names[0]), str(side_names[1]))
        self.collision_penalty = float(collision_penalty)
        self.demo_seed = int(demo_seed)
        self.param_dim = 2 * (_N_CONTROL - 2)
        self.param_bounds = np.tile([low, high], (self.param_dim, 1))
        self._design = clamped_bspline_basis(self.n_states)

    # -- policy ---------------------------------------------------------------

    def control_points(self, params: np.ndarray) -> np.ndarray:
        """``(n, 3, 2)`` free control points of the splines: ``params`` reshaped
        (``coordinates``) or mapped onto the workspace (``unit``)."""
        params = self.check_params(params)
        free = params.reshape(len(params), _N_CONTROL - 2, 2)
        if self.param_space == "unit":
            low, high = self.workspace[:, 0], self.workspace[:, 1]
            free = low + free * (high - low)
        return free

    def spline_points(self, params: np.ndarray) -> np.ndarray:
        """``(n, 5, 2)`` control points: start, the three from ``params``, goal."""
        free = self.control_points(params)
        n = len(free)
        ends = (
            np.broadcast_to(self.start, (n, 1, 2)),
            np.broadcast_to(self.goal, (n, 1, 2)),
        )
        return np.concatenate([ends[0], free, ends[1]], axis=1)

    def paths(self, params: np.ndarray) -> np.ndarray:
        """``(n, n_states, 2)`` states of the ``(n, 6)`` policies ``params``.

        Raises:
            lfbd.utils._memory.MemoryBudgetError: The ``n`` paths (and the scoring's
                temporaries) would not fit in memory.
        """
        check_allocation(
            3 * 16 * len(params) * self.n_states,
            f"n_states = {self.n_states}: {len(params)} rollouts",
        )
        return np.matmul(self._design, self.spline_points(params))

    # -- task -----------------------------------------------------------------

    def score(self, paths: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """Reward ``(n,)``, validity ``(n,)`` and info of ``(n, T, 2)`` paths.

        ``info`` holds ``path_length`` and ``collisions`` (segments touching an
        obstacle), each ``(n,)``.
        """
        paths = np.asarray(paths, dtype=np.float64)
        length, hits, bad = score_paths(paths, self.obstacles, self.workspace)
        segments = paths.shape[1] - 1
        reward = -length - self.collision_penalty * (bad / segments)
        info = {"path_length": length, "collisions": hits}
        return reward, bad == 0, info

    def evaluate(self, params: np.ndarray, seeds: np.ndarray | None = None) -> Rollouts:
        """Rolls out ``(n, 6)`` policies; states are ``(n, n_states, 2)`` positions.

        The environment is deterministic: ``seeds`` is accepted and ignored.
        """
        paths = self.paths(params)
        reward, valid, info = self.score(paths)
        return Rollouts(TrajectoryBatch.from_array(paths), reward, valid, info)

    def transitions(
        self, params: np.ndarray, seeds: np.ndarray | None = None
    ) -> Transitions:
        """The paths as episodes of a point agent: observation ``t`` is state ``t``,
        action ``t`` the displacement to state ``t + 1``, and reward ``t`` that
        segment's share of the task reward (minus its length, minus
        ``collision_penalty / segments`` if it is at fault), so that an episode's
        rewards sum to its reward. A valid path terminates at the goal; an invalid one
        is truncated."""
        paths = self.paths(params)
        n, states = paths.shape[:2]
        segments = np.stack([paths[:, :-1], paths[:, 1:]], axis=2).reshape(-1, 2, 2)
        length, _, bad = score_paths(segments, self.obstacles, self.workspace)
        rewards = -length - self.collision_penalty * (bad / (states - 1))
        episodes = TrajectoryBatch.from_array(paths)
        steps = np.full(n, states - 1)
        return Transitions(
            observations=episodes,
            actions=TrajectoryBatch.from_array(np.diff(paths, axis=1)),
            rewards=TrajectoryBatch.from_array(rewards.reshape(n, states - 1, 1)),
            terminated=self.score(paths)[1] & (steps > 0),
        )

    def validate_states(self, trajectories: TrajectoryBatch) -> np.ndarray:
        """Whether each ``(T_i, 2)`` path is collision-free, stays in the workspace
        and runs from the start to the goal (within 0.25)."""
        paths = resample(trajectories, self.n_states)
        _, valid, _ = self.score(paths)
        ends = np.linalg.norm(paths[:, 0] - self.start, axis=1) <= 0.25
        ends &= np.linalg.norm(paths[:, -1] - self.goal, axis=1) <= 0.25
        return valid & ends

    def _frame(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors along the start-to-goal direction and to its left."""
        along = (self.goal - self.start) / np.linalg.norm(self.goal - self.start)
        return along, np.array([-along[1], along[0]])

    def passing_side(self, paths: np.ndarray) -> np.ndarray:
        """``(n,)`` +1 where a ``(n, T, 2)`` path passes left of the first obstacle
        (above, for the default start and goal), -1 right of it.

        The side is that of the state closest to the obstacle's centre along the
        start-to-goal direction (horizontally, by default).
        """
        paths = np.asarray(paths, dtype=np.float64)
        along, left = self._frame()
        offsets = paths - self.obstacles[0, :2]
        nearest = np.nanargmin(np.abs(offsets @ along), axis=1)
        across = offsets[np.arange(len(paths)), nearest] @ left
        return np.where(across >= 0, 1, -1)

    def modes(self, trajectories: TrajectoryBatch) -> np.ndarray:
        """``(n,)`` ``side_names[0]`` (``"above"``) or ``side_names[1]``
        (``"below"``): the side of the first obstacle."""
        paths = as_trajectory_batch(trajectories).to_padded(fill=np.nan)
        left, right = self.side_names
        return np.where(self.passing_side(paths) > 0, left, right)

    # -- demonstrations -------------------------------------------------------

    def demos(self) -> TrajectoryBatch:
        """Bézier demonstrations, ``(n_demos, n_states, 2)`` as a batch.

        ``multimodal`` gives ``n_demos_per_side`` above then as many below the
        obstacle; ``upper`` and ``lower`` give one side. Every demonstration is
        valid for this environment's own obstacles.
        """
        count = self.n_demos_per_side * (2 if self.demo_set == "multimodal" else 1)
        check_allocation(
            16 * count * self.n_states,
            f"n_states = {self.n_states}: {count} demonstrations",
        )
        rng = np.random.default_rng(self.demo_seed)
        upper = self._bezier_demos(rng, side=+1)
        lower = self._bezier_demos(rng, side=-1)
        chosen = {"multimodal": [upper, lower], "upper": [upper], "lower": [lower]}
        return TrajectoryBatch.from_array(np.concatenate(chosen[self.demo_set]))

    def _bezier_demos(self, rng: np.random.Generator, side: int) -> np.ndarray:
        """Bézier curves whose two inner control points lie on ``side`` (+1 left,
        -1 right of the start-goal line), up to the workspace's edge."""
        demos: list[np.ndarray] = []
        along, left = self._frame()
        span = float(np.linalg.norm(self.goal - self.start))
        extreme = side * self._reach(0.5 * (self.start + self.goal), side * left)
        for _ in range(1000 * self.n_demos_per_side):
            if len(demos) == self.n_demos_per_side:
                break
            a1 = rng.uniform(0.0, 0.4) * span
            a2 = rng.uniform(0.0, 0.4) * span
            o1, o2 = extreme * rng.uniform(0.5, 1.0, size=2)
            first = self.start + a1 * along + o1 * left
            second = self.goal - a2 * along + o2 * left
            control = np.array([self.start, first, second, self.goal])
            path = _bezier(control, self.n_states)
            _, valid, _ = self.score(path[None])
            if valid[0]:
                demos.append(path)
        if len(demos) < self.n_demos_per_side:
            raise RuntimeError(
                "Could not draw valid demonstrations for this obstacle layout; "
                "widen the workspace or move the obstacles."
            )
        return np.stack(demos)

    def _reach(self, point: np.ndarray, direction: np.ndarray) -> float:
        """How far from ``point`` the workspace extends along unit ``direction``."""
        low, high = self.workspace[:, 0], self.workspace[:, 1]
        steps = [
            ((high if d > 0 else low)[i] - point[i]) / d
            for i, d in enumerate(direction)
            if abs(d) > 1e-12
        ]
        return float(min(steps))

    # -- plotting -------------------------------------------------------------

    def plot_background(self, ax: Any) -> None:
        """Draws the obstacles, start and goal on a matplotlib ``Axes``."""
        from matplotlib.patches import Circle

        for cx, cy, r in self.obstacles:
            ax.add_patch(Circle((cx, cy), r, color="0.35", zorder=3))
        ax.plot(*self.start, "o", color="tab:green", zorder=4, label="start")
        ax.plot(*self.goal, "*", color="tab:red", ms=12, zorder=4, label="goal")
        ax.set_xlim(*self.workspace[0])
        ax.set_ylim(*self.workspace[1])
        ax.set_aspect("equal")


class SecondObstaclePlanningEnvironment(PlanningEnvironment):
    """[`PlanningEnvironment`][lfbd.envs.PlanningEnvironment] with a second obstacle
    (post-hoc constraint search).

    Takes the same arguments; ``obstacles`` defaults to the central obstacle plus
    `SECOND_OBSTACLE`.
    """

    def __init__(
        self,
        *,
        obstacles: Sequence[Sequence[float]] = (*DEFAULT_OBSTACLES, SECOND_OBSTACLE),
        **kwargs: Any,
    ) -> None:
        super().__init__(obstacles=obstacles, **kwargs)
