"""The PyBullet scene: a Franka Panda on a table, a cube on the table, headless.

One `FrankaScene` owns one PyBullet client in DIRECT
mode (no GUI, no display), so several scenes (one per Ray actor) never share state.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["FrankaScene"]

#: Joint limits of the Panda's 7 arm joints (panda.urdf), for the IK null space.
LOWER = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
UPPER = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
RANGES = [u - lo for lo, u in zip(LOWER, UPPER, strict=True)]
#: A comfortable configuration the IK is pulled towards (elbow up, hand down).
REST = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8]
#: The link whose position follows the path: the point between the fingertips.
TOOL_LINK = 11
TABLE_TOP = 0.626
#: The IK stops within this distance of its target (a tenth of the default
#: ``ik_tolerance``); a warm-started waypoint gets there in a few iterations.
IK_RESIDUAL = 1e-3
IK_ITERATIONS = 100


class FrankaScene:
    """The table (top at z = 0.626 m), the arm at the table's near edge and a cube.

    Args:
        cube_center: ``(x, y)`` of the cube on the table, metres.
        cube_half_extents: ``(hx, hy, hz)`` of the cube, metres.
    """

    def __init__(
        self, cube_center: Sequence[float], cube_half_extents: Sequence[float]
    ) -> None:
        import pybullet
        import pybullet_data

        self.p = pybullet
        self.client = pybullet.connect(pybullet.DIRECT)
        kw = {"physicsClientId": self.client}
        pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), **kw)
        pybullet.setGravity(0, 0, -9.81, **kw)
        self.table = pybullet.loadURDF(
            "table/table.urdf", [0.5, 0, 0], useFixedBase=True, **kw
        )
        self.robot = pybullet.loadURDF(
            "franka_panda/panda.urdf",
            [0, 0, TABLE_TOP - 0.001],
            useFixedBase=True,
            **kw,
        )
        half = [float(h) for h in cube_half_extents]
        shape = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, **kw)
        visual = pybullet.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.8, 0.2, 0.2, 1], **kw
        )
        center = [float(cube_center[0]), float(cube_center[1]), TABLE_TOP + half[2]]
        self.cube = pybullet.createMultiBody(0, shape, visual, center, **kw)
        self.down = pybullet.getQuaternionFromEuler([np.pi, 0.0, 0.0])
        self.home()

    def home(self) -> None:
        """Puts the arm in its rest configuration, fingers open."""
        for joint, angle in enumerate(REST):
            self.p.resetJointState(
                self.robot, joint, angle, physicsClientId=self.client
            )
        for finger in (9, 10):
            self.p.resetJointState(
                self.robot, finger, 0.04, physicsClientId=self.client
            )

    def ik(
        self, target: Sequence[float], max_iterations: int = IK_ITERATIONS
    ) -> np.ndarray:
        """``(7,)`` joint angles putting the tool at ``target`` ``(x, y, z)``, hand
        pointing down, warm-started from the current joint state.

        The solver stops once the tool is within ``IK_RESIDUAL`` of the target or
        after ``max_iterations``.
        """
        angles = self.p.calculateInverseKinematics(
            self.robot,
            TOOL_LINK,
            list(target),
            self.down,
            lowerLimits=LOWER,
            upperLimits=UPPER,
            jointRanges=RANGES,
            restPoses=REST,
            maxNumIterations=max_iterations,
            residualThreshold=IK_RESIDUAL,
            physicsClientId=self.client,
        )
        return np.asarray(angles[:7])

    def set_joints(self, angles: np.ndarray) -> None:
        """Puts the 7 arm joints at ``(7,)`` ``angles``, at rest (one call)."""
        self.p.resetJointStatesMultiDof(
            self.robot,
            list(range(7)),
            [[float(a)] for a in angles],
            physicsClientId=self.client,
        )

    def drive_joints(self, angles: np.ndarray, substeps: int) -> None:
        """Position control towards ``angles`` for ``substeps`` physics steps."""
        self.p.setJointMotorControlArray(
            self.robot,
            list(range(7)),
            self.p.POSITION_CONTROL,
            targetPositions=[float(a) for a in angles],
            forces=[87.0] * 4 + [12.0] * 3,
            physicsClientId=self.client,
        )
        for _ in range(substeps):
            self.p.stepSimulation(physicsClientId=self.client)

    def tool_position(self) -> np.ndarray:
        """``(3,)`` world position of the tool point."""
        state = self.p.getLinkState(
            self.robot,
            TOOL_LINK,
            computeForwardKinematics=True,
            physicsClientId=self.client,
        )
        return np.asarray(state[4])

    def touches(self) -> bool:
        """Whether any link of the arm touches the cube, or any link but the base
        (bolted onto it) touches the table."""
        kw = {"physicsClientId": self.client}
        if self.p.getClosestPoints(self.robot, self.cube, 0.0, **kw):
            return True
        return any(
            point[3] > 0
            for point in self.p.getClosestPoints(self.robot, self.table, 0.0, **kw)
        )

    def image(self, width: int = 320, height: int = 240) -> np.ndarray:
        """``(height, width, 3)`` uint8 view of the scene (TinyRenderer, headless)."""
        kw = {"physicsClientId": self.client}
        view = self.p.computeViewMatrix(
            [1.3, -0.9, 1.5], [0.45, 0.0, TABLE_TOP], [0, 0, 1], **kw
        )
        projection = self.p.computeProjectionMatrixFOV(
            55, width / height, 0.05, 5.0, **kw
        )
        _, _, rgba, _, _ = self.p.getCameraImage(
            width, height, view, projection, renderer=self.p.ER_TINY_RENDERER, **kw
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]

    def close(self) -> None:
        if self.p.isConnected(self.client):
            self.p.disconnect(self.client)
