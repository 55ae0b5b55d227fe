"""The interface policies' own kinematic models of the arm: the controlled point and its Jacobian.

An interface policy turns a Cartesian twist of the controlled point into joint velocities with the damped
pseudo-inverse of the arm's Jacobian (`joint_velocity`). Each model works in its robot's *task space*, a
twist whose components are named by `components`:

- `PandaArmModel` (`robot="panda"`): robosuite's Panda, `(x, y, z, roll, pitch, yaw)`: the linear velocity
  (m/s) of the controlled point and the angular velocity (rad/s) of the hand about the world axes. The
  MuJoCo model is robosuite's own Panda MJCF (`robosuite/models/assets/robots/panda/robot.xml`), loaded
  with `mujoco` the first time a Jacobian is needed; robosuite itself is never imported.
- `PlanarArmModel` (`robot="planar"`): a planar arm with equal links, `(x, y, theta)`: the end effector's
  velocity and the rate of the last link's angle (`lerobot_latent.tasks.planar.kinematics`).
"""

from __future__ import annotations

import abc
import functools
import importlib.util
import math
from pathlib import Path

import numpy as np
from scipy.linalg.lapack import dposv

from lerobot_latent.tasks.planar import kinematics

#: Twist components of each robot's task space, in order.
PANDA_COMPONENTS = ("x", "y", "z", "roll", "pitch", "yaw")
PLANAR_COMPONENTS = ("x", "y", "theta")
#: Where robosuite's Panda gripper puts its `grip_site` (the `eef` body) in the `right_hand` frame: position
#: and (w, x, y, z) orientation (robosuite/models/assets/grippers/panda_gripper.xml).
PANDA_GRIP_SITE_POS = np.array([0.0, 0.0, 0.097])
PANDA_GRIP_SITE_QUAT = np.array([0.707107, 0.0, 0.0, -0.707107])
PANDA_HAND_BODY = "right_hand"
PANDA_JOINTS = 7


class ArmModel(abc.ABC):
    """Forward kinematics of the controlled point and the Jacobian of the task-space twist."""

    #: Names of the task-space twist components (rows of `jacobian`).
    components: tuple[str, ...]
    #: How many leading components are linear velocities of the controlled point.
    linear_dim: int
    #: Joints of the arm (columns of `jacobian`).
    n_joints: int

    @abc.abstractmethod
    def point(self, q: np.ndarray) -> np.ndarray:
        """World position of the controlled point at joint positions `q`, shape `(linear_dim,)`."""

    @abc.abstractmethod
    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of the twist with respect to the joint velocities, shape `(len(components), n_joints)`."""


@functools.cache
def _panda_mujoco_model():
    """robosuite's Panda arm MJCF, loaded once per process (about a second: the meshes)."""
    import mujoco

    spec = importlib.util.find_spec("robosuite")
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError(
            "--policy.robot=panda builds its kinematic model from robosuite's Panda MJCF, but robosuite is "
            "not installed. Install it (`pip install robosuite==1.5.1`) or use --policy.robot=planar."
        )
    path = Path(spec.origin).parent / "models" / "assets" / "robots" / "panda" / "robot.xml"
    return mujoco.MjModel.from_xml_path(str(path))


class PandaArmModel(ArmModel):
    """robosuite's Panda: the controlled point is the gripper's grip site plus `tool_offset`.

    Args:
        tool_offset: Offset of the controlled point from the grip site, in the grip site's (`eef`) frame, m.
        base_position: World position of the robot's base (the twist is expressed in the world frame, which
            robosuite's table-mounted Panda shares with its base up to this translation), m.
    """

    components = PANDA_COMPONENTS
    linear_dim = 3
    n_joints = PANDA_JOINTS

    def __init__(self, tool_offset: np.ndarray, base_position: np.ndarray):
        import mujoco

        self._mujoco = mujoco
        self.model = _panda_mujoco_model()
        self.data = mujoco.MjData(self.model)
        self.hand = self.model.body(PANDA_HAND_BODY).id
        grip_rotation = np.zeros(9)
        mujoco.mju_quat2Mat(grip_rotation, PANDA_GRIP_SITE_QUAT)
        #: The controlled point in the hand's frame.
        self.offset = PANDA_GRIP_SITE_POS + grip_rotation.reshape(3, 3) @ np.asarray(tool_offset, float)
        self.base_position = np.asarray(base_position, dtype=np.float64)

    def _forward(self, q: np.ndarray) -> np.ndarray:
        """Set the joints, run the kinematics, and return the controlled point in the base frame."""
        self.data.qpos[: self.n_joints] = q[: self.n_joints]
        self._mujoco.mj_kinematics(self.model, self.data)
        self._mujoco.mj_comPos(self.model, self.data)
        rotation = self.data.xmat[self.hand].reshape(3, 3)
        return self.data.xpos[self.hand] + rotation @ self.offset

    def point(self, q: np.ndarray) -> np.ndarray:
        return self.base_position + self._forward(q)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        point = self._forward(q)
        jac_pos, jac_rot = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
        self._mujoco.mj_jac(self.model, self.data, jac_pos, jac_rot, point, self.hand)
        return np.vstack([jac_pos, jac_rot])[:, : self.n_joints]


class PlanarArmModel(ArmModel):
    """A planar arm with `n_joints` revolute joints and equal links; the controlled point is its end effector.

    Args:
        n_joints: Joints of the arm.
        link_length: Length of every link.
        base_position: Position of the arm's base in the plane.
    """

    components = PLANAR_COMPONENTS
    linear_dim = 2

    def __init__(self, n_joints: int, link_length: float, base_position: np.ndarray):
        self.n_joints = n_joints
        self.link_length = link_length
        self.base_position = np.asarray(base_position, dtype=np.float64)

    def point(self, q: np.ndarray) -> np.ndarray:
        return kinematics.end_effector(q, self.link_length, self.base_position)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        if q.ndim == 1:
            # `kinematics.jacobian` of one state in plain floats (the same sums, far fewer NumPy calls).
            angle, sines, cosines = 0.0, [], []
            for joint in q.tolist():
                angle += joint
                sines.append(math.sin(angle))
                cosines.append(math.cos(angle))
            rows = [[0.0] * len(sines), [0.0] * len(sines), [1.0] * len(sines)]
            x = y = 0.0
            for i in range(len(sines) - 1, -1, -1):
                x += sines[i]
                y += cosines[i]
                rows[0][i], rows[1][i] = -self.link_length * x, self.link_length * y
            return np.array(rows)
        positional = kinematics.jacobian(q, self.link_length)
        return np.vstack([positional, np.ones((1, self.n_joints))])


def joint_velocity(
    jac: np.ndarray, twist: np.ndarray, damping: float, max_joint_velocity: float
) -> np.ndarray:
    """Joint velocities `J^T (J J^T + λ² I)^-1 v` for the twist `v`, scaled down uniformly (keeping the
    direction of motion) until every joint is within `±max_joint_velocity`."""
    if jac.ndim == 2 and jac.size:
        # One Jacobian: the same product with fewer NumPy calls (the control step's fallback).
        jjt = jac.dot(jac.T)
        jjt.ravel()[:: len(jjt) + 1] += damping**2
        # J Jᵀ + λ² I is symmetric positive definite for λ > 0: LAPACK's Cholesky solve, called directly.
        solution, info = dposv(jjt, twist)[1:]
        q_dot = jac.T.dot(solution if info == 0 else np.linalg.solve(jjt, twist))
        return q_dot / max(1.0, float(np.abs(q_dot).max()) / max_joint_velocity)
    q_dot = kinematics.damped_least_squares(jac, twist, damping)
    peak = np.max(np.abs(q_dot)) if q_dot.size else 0.0
    return q_dot / max(1.0, peak / max_joint_velocity)
