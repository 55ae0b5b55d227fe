"""The shared scene of the assistive tasks: a Panda at a table, holding a tool, joint-velocity control."""

from __future__ import annotations

from typing import Any

import numpy as np
from robosuite.controllers import load_composite_controller_config
from robosuite.controllers.parts.generic.joint_vel import JointVelocityController
from robosuite.controllers.parts.gripper.simple_grip import SimpleGripController
from robosuite.environments.base import REGISTERED_ENVS
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.objects import MujocoObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import array_to_string, find_elements
from robosuite.utils.observables import Observable, sensor

from robosuite_tasks.descriptions import VectorLayout

#: Gripper command that keeps the fingers closed on the held tool (robosuite's Panda gripper: -1 opens).
GRIPPER_CLOSED = 1.0
#: The part controllers whose torques read only the joint state, the goal and `qfrc_bias` (not the
#: end-effector reference data, Jacobians or mass matrix that robosuite refreshes every substep).
SUBSTEP_CONTROLLERS = (JointVelocityController, SimpleGripController)


def joint_velocity_controller_config(max_joint_velocity: float) -> dict:
    """A Panda composite controller whose arm action is the 7 joint velocities in rad/s, plus the gripper.

    robosuite's JOINT_VELOCITY part controller maps `[input_min, input_max]` onto `[output_min,
    output_max]`; both are `±max_joint_velocity` here, so an action entry *is* a joint velocity.
    """
    config = load_composite_controller_config(controller="BASIC", robot="Panda")
    config["body_parts"] = {
        "right": {
            "type": "JOINT_VELOCITY",
            "input_max": max_joint_velocity,
            "input_min": -max_joint_velocity,
            "output_max": max_joint_velocity,
            "output_min": -max_joint_velocity,
            "kp": 3.0,
            "velocity_limits": [-max_joint_velocity, max_joint_velocity],
            "interpolation": None,
            "ramp_ratio": 0.2,
            "gripper": {"type": "GRIP"},
        }
    }
    return config


class AssistiveEnv(ManipulationEnv):
    """A Panda on a table that holds a tool from the start (the assistive-arm setting of Losey et al.).

    Subclasses build the task: the held tool (`_make_tool`), the scene objects (`_make_objects`), the
    per-episode randomization and hidden goal (`_sample_episode`), the task context (`task_state`, its
    entries named by `task_state_feature`) and the outcome (`_check_success`, `task_metrics`). The hidden
    goal is exposed as `goal` (named by `goal_names`, in `goal_units`) and `task_description`, for
    recorders and simulated operators; it is never part of an observable.

    Randomness comes only from `self.rng` (a `numpy.random.Generator`): replacing it with a seeded
    generator before `reset()` makes the episode deterministic. The robot starts at `home_qpos` without
    noise, like the fixed start state of the paper's studies; `start_noise > 0` perturbs each arm joint
    of the start by Gaussian noise (see `perturb_start`), for demonstrations that cover more than one start.

    Action: 7 arm joint velocities in rad/s (bounded by `max_joint_velocity`), then the gripper command
    (robosuite's Panda gripper integrates its sign: +1 closes, -1 opens). The tool is rigidly held, so the
    gripper is a button that only moves the fingers.

    Args:
        max_joint_velocity: Bound of every arm joint-velocity command, rad/s.
        start_noise: Standard deviation (rad) of the Gaussian noise added to every arm joint of
            `home_qpos` at each reset (0: every episode starts at home).
        table_full_size: x, y and z dimensions of the table.
        use_camera_obs: Include the images of `camera_names` in the observations.
        has_renderer: Open an on-screen viewer.
        has_offscreen_renderer: Create the off-screen renderer (needed for camera observations).
        render_camera: Camera of the on-screen viewer.
        control_freq: Control rate, Hz: one action every `1 / control_freq` seconds.
        horizon: Episode length in steps (robosuite's `done` after it unless `ignore_done`).
        ignore_done: Never report `done`; the caller decides when an episode ends.
        hard_reset: Reload the model on every reset (slow; the scene is re-randomized either way).
        camera_names: Camera(s) rendered into observations.
        camera_heights: Image height(s), pixels.
        camera_widths: Image width(s), pixels.
        seed: Seed of `self.rng`.
        renderer: robosuite's on-screen renderer.
    """

    #: Initial arm joint positions (rad).
    home_qpos: np.ndarray
    #: Names of the entries of `goal`.
    goal_names: tuple[str, ...] = ()
    #: Unit of each entry of `goal` ("1" for an index or a fraction).
    goal_units: tuple[str, ...] = ()
    #: Seed of the current episode's reset (set by the gym env before `reset()`; `None`: unseeded).
    episode_seed: int | None = None

    def __init__(
        self,
        max_joint_velocity: float = 1.0,
        start_noise: float = 0.0,
        table_full_size: tuple[float, float, float] = (0.8, 0.8, 0.05),
        use_camera_obs: bool = False,
        has_renderer: bool = False,
        has_offscreen_renderer: bool = False,
        render_camera: str = "frontview",
        control_freq: float = 20,
        horizon: int = 1000,
        ignore_done: bool = True,
        hard_reset: bool = False,
        camera_names: str | list[str] = "agentview",
        camera_heights: int | list[int] = 128,
        camera_widths: int | list[int] = 128,
        seed: int | None = None,
        renderer: str = "mjviewer",
    ):
        if not max_joint_velocity > 0:
            raise ValueError(f"max_joint_velocity must be positive, got {max_joint_velocity}.")
        if not (np.isfinite(start_noise) and start_noise >= 0):
            raise ValueError(f"start_noise must be a finite standard deviation >= 0 rad, got {start_noise}.")
        self.max_joint_velocity = max_joint_velocity
        self.start_noise = float(start_noise)
        self.table_full_size = table_full_size
        self.table_offset = np.array((0.0, 0.0, 0.8))
        #: What `_pre_action` runs between policy steps (set at each policy step).
        self._substep_parts: list[tuple] | None = None
        super().__init__(
            robots="Panda",
            controller_configs=joint_velocity_controller_config(max_joint_velocity),
            gripper_types="default",
            initialization_noise=None,
            use_camera_obs=use_camera_obs,
            has_renderer=has_renderer,
            has_offscreen_renderer=has_offscreen_renderer,
            render_camera=render_camera,
            control_freq=control_freq,
            lite_physics=True,
            horizon=horizon,
            ignore_done=ignore_done,
            hard_reset=hard_reset,
            camera_names=camera_names,
            camera_heights=camera_heights,
            camera_widths=camera_widths,
            renderer=renderer,
            seed=seed,
        )

    # --- task hooks -------------------------------------------------------------------------------
    def _make_tool(self) -> tuple[MujocoObject, np.ndarray, np.ndarray, float]:
        """The held tool: the object, its position and (w, x, y, z) orientation in the gripper's `eef` frame,
        and the half-width where the fingers close on it (m)."""
        raise NotImplementedError

    def _make_objects(self) -> list[MujocoObject]:
        """The objects placed in the scene (not held)."""
        raise NotImplementedError

    def _sample_episode(self) -> None:
        """Randomize the scene and draw the hidden goal from `self.rng` (the robot is already at home)."""
        raise NotImplementedError

    @property
    def goal(self) -> np.ndarray:
        """The episode's hidden goal, float32, named by `goal_names`."""
        raise NotImplementedError

    @property
    def task_description(self) -> str:
        """Natural-language description of the episode's goal."""
        raise NotImplementedError

    def task_state(self) -> np.ndarray:
        """Object and goal context that a user could see (the `environment_state` observation)."""
        raise NotImplementedError

    #: Names, units and meaning of the entries of `task_state()`, by object and axis (`fork_tip_x`, ...).
    task_state_feature: VectorLayout

    def task_metrics(self) -> dict[str, Any]:
        """Task-specific outcome measures reported in `info`."""
        return {}

    # --- robosuite hooks --------------------------------------------------------------------------
    def _load_model(self) -> None:
        """Table arena, the Panda at home holding the tool, and the task's objects."""
        super()._load_model()
        robot = self.robots[0]
        robot.init_qpos = np.array(self.home_qpos)
        robot.robot_model.set_base_xpos(robot.robot_model.base_xpos_offset["table"](self.table_full_size[0]))

        self.tool, tool_pos, tool_quat, self.grip_half_width = self._make_tool()
        tool_body = self.tool.get_obj()
        tool_body.set("pos", array_to_string(tool_pos))
        tool_body.set("quat", array_to_string(tool_quat))
        eef = find_elements(
            root=robot.robot_model.worldbody,
            tags="body",
            attribs={"name": f"{robot.gripper['right'].naming_prefix}eef"},
            return_first=True,
        )
        eef.append(tool_body)
        robot.robot_model.merge_assets(self.tool)
        # The tool is part of the hand (held rigidly); "closed" fingers stop on its surface.
        for actuator in robot.robot_model.actuator.iter("position"):
            if actuator.get("joint").endswith("finger_joint1"):
                actuator.set("ctrlrange", f"{self.grip_half_width} 0.04")
            elif actuator.get("joint").endswith("finger_joint2"):
                actuator.set("ctrlrange", f"-0.04 {-self.grip_half_width}")

        arena = TableArena(table_full_size=self.table_full_size, table_offset=self.table_offset)
        arena.set_origin([0, 0, 0])
        self.objects = self._make_objects()
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot.robot_model],
            mujoco_objects=self.objects,
        )

    def _setup_references(self) -> None:
        """Indices of the arm's joints and the gripper's fingers in qpos/qvel."""
        super()._setup_references()
        robot = self.robots[0]
        self.arm_qpos_indexes = np.array(robot._ref_joint_pos_indexes)
        self.arm_qvel_indexes = np.array(robot._ref_joint_vel_indexes)
        self.finger_qpos_indexes = np.array(robot._ref_gripper_joint_pos_indexes["right"])
        self.grip_site = robot.gripper["right"].important_sites["grip_site"]

    def _setup_observables(self) -> dict[str, Observable]:
        """Adds `task_state`: the task's object and goal context (see `task_state`)."""
        observables = super()._setup_observables()

        @sensor(modality="object")
        def task_state(obs_cache):
            return self.task_state()

        observables["task_state"] = Observable(
            name="task_state", sensor=task_state, sampling_rate=self.control_freq
        )
        return observables

    def _pre_action(self, action: np.ndarray, policy_step: bool = False) -> None:
        """robosuite's own control at a policy step; between policy steps (the other substeps of one
        `step`) the same part controllers compute the same torques from the fresh joint state, without
        the work only a policy step's bookkeeping reads: robosuite's `Controller.update` would also
        recompute the end-effector reference pose, velocities and Jacobians and the mass matrix every
        substep, which these controllers never read (the next policy step refreshes them), and check
        the action's size three times. Identical commands, so identical physics
        (tests/test_robosuite_tasks.py compares the states bit for bit)."""
        if policy_step or self._substep_parts is None:
            super()._pre_action(action, policy_step)
            self._substep_parts = self._lean_substep_parts()
            return
        data = self.sim.data
        for controller, actuators, low, high in self._substep_parts:
            controller.joint_pos = np.array(data.qpos[controller.qpos_index])
            controller.joint_vel = np.array(data.qvel[controller.qvel_index])
            controller.new_update = False  # the state is set: `run_controller`'s update is a no-op
            data.ctrl[actuators] = np.clip(controller.run_controller(), low, high)

    def _lean_substep_parts(self) -> list[tuple] | None:
        """Every enabled part controller of the robot with its actuators and their control range, as
        `FixedBaseRobot.control` applies them; `None` (robosuite's path every substep) unless every
        one is a `SUBSTEP_CONTROLLERS` type."""
        robot = self.robots[0]
        controllers = robot.composite_controller.part_controllers
        parts = []
        for name, controller in controllers.items():
            if not robot._enabled_parts.get(name, False):
                continue
            if type(controller) not in SUBSTEP_CONTROLLERS:
                return None
            actuators = np.asarray(robot._ref_actuators_indexes_dict[name])
            low, high = self.sim.model.actuator_ctrlrange[actuators].T
            parts.append((controller, actuators, np.array(low), np.array(high)))
        return parts

    def perturb_start(self) -> None:
        """Add Gaussian noise of `start_noise` rad to every arm joint of the (home) start, clipped to the
        joint ranges. It is drawn from a child of `self.rng` (`Generator.spawn`), which leaves the stream
        of `self.rng` as it is: a seeded episode's scene and goal do not depend on `start_noise`."""
        if self.start_noise == 0:
            return
        noise = self.rng.spawn(1)[0].normal(0.0, self.start_noise, size=len(self.arm_qpos_indexes))
        robot = self.robots[0]
        low, high = self.sim.model.jnt_range[robot._ref_joint_indexes].T
        qpos = np.clip(self.arm_qpos() + noise, low, high)
        self.sim.data.qpos[self.arm_qpos_indexes] = qpos
        self.sim.data.qvel[self.arm_qvel_indexes] = 0.0
        self.sim.forward()

    def _reset_internal(self) -> None:
        """Robot at home (perturbed by `start_noise`), fingers closed on the tool, then the task's
        randomization."""
        super()._reset_internal()
        self.perturb_start()
        self.sim.data.qpos[self.finger_qpos_indexes] = [self.grip_half_width, -self.grip_half_width]
        self.robots[0].gripper["right"].current_action = np.array([-GRIPPER_CLOSED, GRIPPER_CLOSED])
        self._sample_episode()
        self.sim.forward()

    @property
    def table_height(self) -> float:
        """Height of the table top, m."""
        return float(self.table_offset[2])

    def arm_qpos(self) -> np.ndarray:
        """The 7 arm joint positions, rad."""
        return np.array(self.sim.data.qpos[self.arm_qpos_indexes])

    def gripper_opening(self) -> float:
        """Distance between the two fingers, m."""
        q = self.sim.data.qpos[self.finger_qpos_indexes]
        return float(q[0] - q[1])

    def site_position_at(self, arm_qpos: np.ndarray, site: str) -> np.ndarray:
        """World position of a site if the arm stood at `arm_qpos` (forward kinematics only; the
        simulation state is restored)."""
        qpos = np.array(self.sim.data.qpos)
        self.sim.data.qpos[self.arm_qpos_indexes] = arm_qpos
        self.sim.forward()
        position = np.array(self.sim.data.site_xpos[self.sim.model.site_name2id(site)])
        self.sim.data.qpos[:] = qpos
        self.sim.forward()
        return position

    @property
    def tool_tip_site(self) -> str:
        """The site at the held tool's working end, whose motion a person watches (tasks name theirs; the
        gripper's grip site otherwise)."""
        return self.grip_site

    def site_pose(self, site: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation matrix of a site."""
        site_id = self.sim.model.site_name2id(site)
        return np.array(self.sim.data.site_xpos[site_id]), np.array(self.sim.data.site_xmat[site_id]).reshape(
            3, 3
        )


# robosuite registers every environment class it sees; the abstract base is not a task of its own.
REGISTERED_ENVS.pop(AssistiveEnv.__name__, None)
